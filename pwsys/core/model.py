"""The numeric hybrid model: plain arrays, no symbols, no files.

The state the engine integrates is the *input-augmented* state
``z = [x, 1, sin(w1 t), cos(w1 t), ..., sin(wq t), cos(wq t)]``: constant and
harmonic inputs are the output of a small linear generator, so every mode is
a time-invariant ``z' = M z`` whose step is exactly ``expm(M h) z``. Guards,
resets and affine outputs are rows and matrices acting on ``z``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

RISING, FALLING, EITHER = 1, -1, 0
DIRECTION_NAMES = {RISING: "rising", FALLING: "falling", EITHER: "either"}


@dataclass(frozen=True)
class InputGenerator:
    """The exact generator of the inputs: a constant and one pair per frequency."""

    omegas: np.ndarray  # (q,) angular frequencies in rad/s

    @property
    def size(self) -> int:
        return 1 + 2 * len(self.omegas)

    def state(self, t: float) -> np.ndarray:
        """Generator state ``[1, sin w1 t, cos w1 t, ...]`` at time ``t``, exactly."""
        w = np.empty(self.size)
        w[0] = 1.0
        ph = self.omegas * t
        w[1::2] = np.sin(ph)
        w[2::2] = np.cos(ph)
        return w

    def states(self, t: np.ndarray) -> np.ndarray:
        """Generator states at many times, shape ``(len(t), size)``."""
        t = np.asarray(t, dtype=float)
        w = np.empty((t.size, self.size))
        w[:, 0] = 1.0
        ph = np.outer(t, self.omegas)
        w[:, 1::2] = np.sin(ph)
        w[:, 2::2] = np.cos(ph)
        return w

    def matrix(self) -> np.ndarray:
        """The generator's own block of ``M``."""
        g = np.zeros((self.size, self.size))
        for k, om in enumerate(self.omegas):
            s, c = 1 + 2 * k, 2 + 2 * k
            g[s, c] = om
            g[c, s] = -om
        return g


@dataclass(frozen=True)
class Guard:
    """A guard of one mode: fires when ``row @ z`` crosses zero."""

    row: np.ndarray  # (N,)
    text: str


@dataclass(frozen=True)
class TransitionRule:
    """One way out of a mode."""

    name: str
    source: int
    target: int
    guard: int  # index into the source mode's guards
    direction: int  # RISING, FALLING or EITHER
    priority: int
    reset: np.ndarray | None  # (N, N) or None for identity
    condition: Callable[[np.ndarray], bool] | None = None
    condition_text: str | None = None
    # The condition as affine comparisons (all must hold): rows @ z >= 0 (> 0 where
    # strict). None when there is no condition or it is not of that form.
    condition_rows: np.ndarray | None = None
    condition_strict: np.ndarray | None = None


@dataclass(frozen=True)
class Mode:
    """A linear mode ``z' = M z`` with its guards and outputs."""

    name: str
    M: np.ndarray  # (N, N)
    guards: tuple[Guard, ...]
    transitions: tuple[TransitionRule, ...]  # leaving this mode, sorted by priority
    output_rows: np.ndarray  # (n_out, N); rows of non-affine outputs are NaN
    output_funcs: tuple[tuple[int, Callable[[np.ndarray], np.ndarray]], ...] = ()
    terminal: bool = False
    rhs: Callable[[np.ndarray], np.ndarray] | None = None  # non-linear flow x' = rhs(z)
    jac: Callable[[np.ndarray], np.ndarray] | None = None  # d rhs / d x (n x n)
    # Non-affine outputs that are quadratic forms: (output index, Q) with y = z^T Q z.
    output_quads: tuple[tuple[int, np.ndarray], ...] = ()

    @property
    def nonlinear(self) -> bool:
        """True for a mode integrated numerically (its ``M`` is unused)."""
        return self.rhs is not None

    def outputs(self, Z: np.ndarray) -> np.ndarray:
        """Outputs at augmented states ``Z`` (shape ``(k, N)``) -> ``(k, n_out)``.

        Non-affine outputs are evaluated from their expressions (the reference);
        :meth:`outputs_by_forms` is the faster equivalent for many states.
        """
        Y = Z @ self.output_rows.T
        for i, fn in self.output_funcs:
            Y[:, i] = np.broadcast_to(fn(Z.T), Y.shape[0])
        return Y

    def outputs_by_forms(self, Z: np.ndarray) -> np.ndarray:
        """:meth:`outputs` with quadratic outputs as forms ``z^T Q z`` (one product for all).

        Equal to :meth:`outputs` to rounding (the form is the expanded
        polynomial); only outputs that are neither affine nor quadratic go
        through their expression closures.
        """
        plan = self.__dict__.get("_forms_plan")
        if plan is None:
            idx = np.array([k for k, _ in self.output_quads], dtype=np.intp)
            N = self.output_rows.shape[1]
            # Forms side by side: Z @ Qh gives every (Z Q_q) in one product.
            Qh = (np.concatenate([Q for _, Q in self.output_quads], axis=1) if idx.size
                  else np.zeros((N, 0)))
            quad = set(idx.tolist())
            rest = tuple((i, fn) for i, fn in self.output_funcs if i not in quad)
            plan = (idx, Qh, rest)
            object.__setattr__(self, "_forms_plan", plan)
        idx, Qh, rest = plan
        Y = Z @ self.output_rows.T
        if idx.size:
            k = Z.shape[0]
            Y[:, idx] = np.einsum("kqn,kn->kq", (Z @ Qh).reshape(k, idx.size, -1), Z)
        for i, fn in rest:
            Y[:, i] = np.broadcast_to(fn(Z.T), Y.shape[0])
        return Y


@dataclass(frozen=True)
class HybridModel:
    """A piecewise-linear hybrid system with every parameter fixed."""

    name: str
    state_names: tuple[str, ...]
    output_names: tuple[str, ...]
    input_names: tuple[str, ...]
    modes: tuple[Mode, ...]
    generator: InputGenerator
    input_rows: np.ndarray  # (n_inputs, N): inputs as rows on z
    initial_mode: int
    initial_state: np.ndarray  # (n,)
    t0: float
    cyclic: np.ndarray  # (n,) bool: states left out of periodicity checks
    parameters: dict[str, float] = field(default_factory=dict)
    source: str = ""
    solver: dict[str, object] = field(default_factory=dict)  # solve_ivp options

    @property
    def smooth(self) -> bool:
        """True if some mode is non-linear (integrated with solve_ivp)."""
        return any(m.nonlinear for m in self.modes)

    @property
    def n(self) -> int:
        """Number of (physical) states."""
        return len(self.state_names)

    @property
    def N(self) -> int:
        """Size of the input-augmented state."""
        return self.n + self.generator.size

    @property
    def mode_names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.modes)

    def mode_index(self, name: str) -> int:
        """Index of the mode called ``name``."""
        try:
            return self.mode_names.index(name)
        except ValueError:
            raise KeyError(f"no mode '{name}' (modes: {', '.join(self.mode_names)})") from None

    def augment(self, t: float, x: np.ndarray) -> np.ndarray:
        """The augmented state at time ``t`` for physical state ``x``."""
        return np.concatenate([np.asarray(x, dtype=float), self.generator.state(t)])
