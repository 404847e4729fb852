"""The numeric model: one representation of an instantiated model, for every engine and analysis.

A :class:`NumericModel` is plain arrays, batched over ``K`` parameter sets
(leading axis), plus a :class:`Structure` that does not depend on parameter
values: names, the transition table, which signals are affine, quadratic or
general. It has no symbols and no closures, so it pickles: a sweep ships it to
processes and Dask workers. ``model[k]`` is the model of one parameter set.

The state the engine integrates is the *input-augmented* state
``z = [x, 1, sin(w1 t), cos(w1 t), ..., sin(wq t), cos(wq t)]``: constant and
harmonic inputs are the output of a small linear generator, so every linear
mode is a time-invariant ``z' = M z`` whose step is exactly ``expm(M h) z``.
Guards, resets, conditions and affine outputs are rows acting on ``z``.

Signals are the states followed by the outputs (``n + n_out`` of them). Per
mode, a signal is ``rows @ z`` (affine), ``z^T Q z`` (quadratic: energies,
powers) or a :class:`~pwsys.core.program.Program` of ``[z, p]`` (general).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property
from typing import Any, Protocol, TypeVar, runtime_checkable

import numpy as np

from ..errors import ParameterError, SimulationError, Unexplored
from .program import Bound, Program

PER_SET = "per set"  # cache keys (PER_SET, name): derived per parameter set, axis 0
SIGNALS_MADE = "signals made"  # cache key: whether the outputs hold numbers

RISING, FALLING, EITHER = 1, -1, 0
DIRECTION_NAMES = {RISING: "rising", FALLING: "falling", EITHER: "either"}
AFFINE, QUADRATIC, GENERAL = 0, 1, 2


@dataclass(frozen=True, eq=False)
class Structure:
    """What does not depend on parameter values.

    Rules (transitions) are numbered over the whole model, mode by mode, each
    mode's in priority order: mode ``m`` leaves through rules
    ``rule_ptr[m]:rule_ptr[m+1]``. Conditions are affine comparisons joined by
    *and*: rule ``r`` holds where ``cond_rows[c] @ z >= 0`` (``> 0`` where
    ``cond_strict[c]``) for ``c`` in ``cond_ptr[r]:cond_ptr[r+1]``.
    """

    name: str
    source: str
    state_names: tuple[str, ...]
    output_names: tuple[str, ...]
    input_names: tuple[str, ...]
    mode_names: tuple[str, ...]
    parameter_names: tuple[str, ...]
    units: Mapping[str, str]
    cyclic: np.ndarray  # (n,) bool: states left out of periodicity checks
    initial_mode: int
    t0: float
    n_freq: int  # q: harmonic frequencies of the input generator
    nonlinear: np.ndarray  # (nm,) bool: integrated with solve_ivp
    n_guards: np.ndarray  # (nm,) int
    guard_text: tuple[tuple[str, ...], ...]
    rule_ptr: np.ndarray  # (nm + 1,)
    rule_source: np.ndarray  # (R,)
    rule_guard: np.ndarray  # (R,) index into the source mode's guards
    rule_direction: np.ndarray  # (R,) RISING, FALLING or EITHER
    rule_target: np.ndarray  # (R,)
    rule_name: tuple[str, ...]
    cond_ptr: np.ndarray  # (R + 1,)
    cond_strict: np.ndarray  # (C,) bool
    condition_text: tuple[str | None, ...]
    want: np.ndarray  # (nm, gm, 2) bool: some rule listens to rising / falling crossings
    signal_kind: np.ndarray  # (nm, n_sig) AFFINE, QUADRATIC or GENERAL
    general: tuple[tuple[tuple[int, Program], ...], ...]  # per mode: (signal, program)
    # Non-linear modes: x' = M z + terms, with the terms' state derivatives.
    nonlinear_terms: tuple[tuple[tuple[int, Program], ...], ...]
    nonlinear_jac: tuple[tuple[tuple[int, int, Program], ...], ...]
    solver: Mapping[str, Any] = field(default_factory=dict)  # solve_ivp options
    # Composed models: (element, its mode in each of the model's modes), per element.
    regions: tuple[tuple[str, tuple[str, ...]], ...] = ()
    # Composed models: crossings (nm, gm, 2) some rule must accept (else the motion has no
    # consistent continuation), and each rule's preference class among its event's rules
    # (equal classes that both hold are a choice the preference does not make).
    must_fire: np.ndarray | None = None
    rule_rank: np.ndarray | None = None
    # (nm,) bool: a composed model's combinations not generated yet (a run entering one
    # stops: :class:`~pwsys.errors.Unexplored`); None if every mode is.
    unexplored: np.ndarray | None = None
    element_modes: tuple[tuple[str, ...], ...] = ()  # composed: each element's modes

    @property
    def n(self) -> int:
        """Number of (physical) states."""
        return len(self.state_names)

    @property
    def N(self) -> int:
        """Size of the input-augmented state."""
        return self.n + 1 + 2 * self.n_freq

    @property
    def n_modes(self) -> int:
        return len(self.mode_names)

    @property
    def signal_names(self) -> tuple[str, ...]:
        """States, then outputs."""
        return self.state_names + self.output_names

    @cached_property
    def required(self) -> np.ndarray:
        """(nm, gm, 2) bool: :attr:`must_fire`, all False for a hand-written model."""
        if self.must_fire is not None:
            return self.must_fire
        return np.zeros_like(self.want)

    @cached_property
    def stubs(self) -> np.ndarray:
        """(nm,) bool: :attr:`unexplored`, all False where every mode is generated."""
        if self.unexplored is not None:
            return self.unexplored
        return np.zeros(self.n_modes, dtype=bool)

    @cached_property
    def acyclic(self) -> np.ndarray:
        """(n,) bool: the states in periodicity checks (not cyclic). Shared: do not modify."""
        return ~self.cyclic

    @cached_property
    def smooth(self) -> bool:
        """True if the model's mode is non-linear (integrated with solve_ivp)."""
        return bool(self.nonlinear.any())

    @cached_property
    def general_signals(self) -> tuple[int, ...]:
        """Signals with no affine or quadratic form in some mode (sampled statistics)."""
        return tuple(sorted({s for per in self.general for s, _ in per}))

    def mode_index(self, mode: str | int) -> int:
        """Index of a mode given by name or index."""
        if isinstance(mode, int | np.integer):
            if not 0 <= int(mode) < self.n_modes:
                raise KeyError(f"no mode {mode} (the model has {self.n_modes})")
            return int(mode)
        try:
            k = self.mode_names.index(mode)
        except ValueError:
            if self.names_combination(mode):  # a composed model's, not generated yet
                raise Unexplored(mode) from None
            raise KeyError(f"no mode '{mode}' (modes: {', '.join(self.mode_names)})") from None
        if self.stubs[k]:  # named, its equations not generated yet
            raise Unexplored(mode)
        return k

    def names_combination(self, mode: str) -> bool:
        """True if ``mode`` is a composed model's combination of its elements' modes."""
        return combination_of(mode, self.element_modes) is not None


def combination_of(mode: str, element_modes: Sequence[Sequence[str]]) -> tuple[str, ...] | None:
    """The elements' modes a composed model's mode name stands for (``a__b__c``, one
    element's mode alone if there is one element), or None if it names none."""
    parts = tuple(mode.split("__")) if len(element_modes) > 1 else (mode,)
    if not element_modes or len(parts) != len(element_modes) or any(
            p not in modes for p, modes in zip(parts, element_modes, strict=True)):
        return None
    return parts


@dataclass(frozen=True, eq=False)
class NumericModel:
    """A model's arrays for ``K`` parameter sets (leading axis ``K``).

    Attributes
    ----------
    structure : Structure
        Names and tables shared by every parameter set.
    parameters : ndarray, shape (K, n_p)
        The parameter values, in ``structure.parameter_names`` order.
    M : ndarray, shape (K, n_modes, N, N)
        Each mode's ``z' = M z`` (generator block included).
    guards : ndarray, shape (K, n_modes, gm, N)
        Guard rows (mode ``m`` uses its first ``n_guards[m]``).
    resets : ndarray, shape (K, R, N, N)
        Reset matrix of each rule (identity where none).
    cond_rows : ndarray, shape (K, C, N)
        Rows of the rules' affine conditions.
    signal_rows, signal_quads : ndarray, shapes (K, n_modes, n_sig, N[, N])
        Affine rows and quadratic forms of the signals (zero where not of that kind).
    input_rows : ndarray, shape (K, n_inputs, N)
        The inputs as rows on ``z``.
    omegas : ndarray, shape (K, q)
        Angular frequencies of the input generator (rad/s).
    x0 : ndarray, shape (K, n)
        Initial states.
    """

    structure: Structure
    parameters: np.ndarray
    M: np.ndarray
    guards: np.ndarray
    resets: np.ndarray
    cond_rows: np.ndarray
    signal_rows: np.ndarray
    signal_quads: np.ndarray
    input_rows: np.ndarray
    omegas: np.ndarray
    x0: np.ndarray
    # What engines derive from the arrays (kernel packs, spectral radii), kept with
    # the object it belongs to; never pickled.
    cache: dict[Any, Any] = field(default_factory=dict, repr=False, compare=False)

    _ARRAYS = ("parameters", "M", "guards", "resets", "cond_rows", "signal_rows",
               "signal_quads", "input_rows", "omegas", "x0")

    def __post_init__(self) -> None:
        K = self.M.shape[0]
        for name in self._ARRAYS:
            if getattr(self, name).shape[0] != K:
                raise ValueError(f"NumericModel: {name} has {getattr(self, name).shape[0]} "
                                 f"parameter sets, M has {K}")

    def __getstate__(self) -> dict[str, Any]:
        state = {k: getattr(self, k) for k in ("structure", *self._ARRAYS)}
        state["cache"] = {}
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, v)

    def __len__(self) -> int:
        return self.M.shape[0]

    @property
    def signals_made(self) -> bool:
        """Whether the outputs' rows and forms hold numbers: a model made for period maps
        only (``CompiledModel.numeric(..., signals=False)``) may hold NaN there, and its
        statistics could not pass for numbers."""
        made = self.cache.get(SIGNALS_MADE)
        if made is None:
            made = self.cache[SIGNALS_MADE] = not np.isnan(self.signal_rows).any()
        return made

    def __getitem__(self, index: int | slice | Sequence[int] | np.ndarray) -> NumericModel:
        """The model of parameter set ``index`` (keeps the leading axis: ``K = 1``)."""
        if isinstance(index, int | np.integer):
            k = int(index)
            if not -len(self) <= k < len(self):
                raise IndexError(f"parameter set {k} of {len(self)}")
            k %= len(self)
            index = slice(k, k + 1)
        # The arrays were checked when this model was made: the subset skips the checks
        # of __init__ (a sweep takes one subset per point).
        out = object.__new__(NumericModel)
        put = object.__setattr__
        put(out, "structure", self.structure)
        for a in self._ARRAYS:
            put(out, a, self.__dict__[a][index])
        cache: dict[Any, Any] = {}
        for key, derived in self.cache.items():  # the subset's rows stay valid
            if isinstance(key, tuple) and key[0] == PER_SET:
                cache[key] = tuple(d[index] for d in derived) if isinstance(derived, tuple) \
                    else derived[index]
        put(out, "cache", cache)
        return out

    def __repr__(self) -> str:
        return (f"NumericModel({self.name!r}, K={len(self)}, states={list(self.state_names)}, "
                f"modes={list(self.mode_names)})")

    # Names, forwarded from the structure.
    @property
    def name(self) -> str:
        return self.structure.name

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.structure.state_names

    @property
    def output_names(self) -> tuple[str, ...]:
        return self.structure.output_names

    @property
    def input_names(self) -> tuple[str, ...]:
        return self.structure.input_names

    @property
    def mode_names(self) -> tuple[str, ...]:
        return self.structure.mode_names

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return self.structure.parameter_names

    @property
    def n(self) -> int:
        return self.structure.n

    @property
    def N(self) -> int:
        return self.structure.N

    @property
    def smooth(self) -> bool:
        return self.structure.smooth

    def mode_index(self, mode: str | int) -> int:
        return self.structure.mode_index(mode)

    def per_set(self, name: str, compute: Callable[[NumericModel], Any]) -> Any:
        """``compute(self)``, a quantity derived from every parameter set at once (an array
        with leading axis K, or a tuple of them), kept with the model and with every subset
        taken from it (``model[k]``): a sweep derives it once for all its points."""
        key = (PER_SET, name)
        out = self.cache.get(key)
        if out is None:
            out = self.cache[key] = compute(self)
        return out

    def single(self) -> NumericModel:
        """This model, which must hold one parameter set."""
        if len(self) != 1:
            raise ValueError(f"a run needs one parameter set, this model holds {len(self)} "
                             "(select one: model[k])")
        return self

    def parameter_values(self, k: int = 0) -> dict[str, float]:
        """Parameter values of set ``k`` by name."""
        return dict(zip(self.parameter_names, self.parameters[k].tolist(), strict=True))

    def generator(self, t: np.ndarray | float, k: int = 0) -> np.ndarray:
        """The input generator's states ``[1, sin w1 t, cos w1 t, ...]`` at times ``t``."""
        from .kernel.linalg import generator_states  # the one generator formula

        t = np.asarray(t, dtype=float)
        omegas = np.ascontiguousarray(self.omegas[k])
        w = np.empty((t.size, 1 + 2 * omegas.shape[0]))
        generator_states(omegas, np.ascontiguousarray(t.ravel()), w)
        return w.reshape(t.shape + w.shape[1:])

    def augment(self, t: float, x: np.ndarray, k: int = 0) -> np.ndarray:
        """The augmented state at time ``t`` for physical state ``x``."""
        return np.concatenate([np.asarray(x, dtype=float), self.generator(t, k)])

    def inputs(self, Z: np.ndarray, k: int = 0) -> np.ndarray:
        """The inputs at augmented states ``Z`` (shape ``(s, N)``): shape ``(s, n_inputs)``."""
        return Z @ self.input_rows[k].T

    def signals(self, mode: int, Z: np.ndarray, k: int = 0) -> np.ndarray:
        """States and outputs of ``mode`` at augmented states ``Z``: shape ``(s, n_sig)``."""
        from .kernel import signal_values  # the one evaluation of rows and forms

        st = self.structure
        Z = np.ascontiguousarray(Z, dtype=float).reshape(-1, self.N)
        Y = np.full((Z.shape[0], len(st.signal_names)), np.nan)
        signal_values(self.signal_rows[k], self.signal_quads[k], st.signal_kind, int(mode),
                      Z, Y)
        general = st.general[mode]
        if general and Z.shape[0]:
            env = Bound(Z.T, self.parameters[k], self.N)
            with np.errstate(all="ignore"):
                for s, prog in general:
                    Y[:, s] = np.broadcast_to(prog(env), Z.shape[0])
        return Y

    def forcing_period(self, k: int = 0) -> float:
        """Common period of the harmonic inputs of set ``k`` (s).

        Raises
        ------
        ParameterError
            If the model has no harmonic input, or incommensurate frequencies.
        """
        T = float(self.forcing_periods()[k])
        if T != T:  # NaN: no period; period_of says why
            period_of(self.omegas[k])
        return T

    def forcing_periods(self) -> np.ndarray:
        """:meth:`forcing_period` of every parameter set, NaN where there is none (derived
        for all sets at once, kept with the model and its subsets)."""
        return self.per_set("forcing periods", _periods)

    def with_solver(self, **options: Any) -> NumericModel:
        """The same model with ``solve_ivp`` options for its non-linear mode changed."""
        solver = dict(self.structure.solver)
        solver.update({k: v for k, v in options.items() if v is not None})
        st = _replace(self.structure, solver=solver)
        return NumericModel(st, *(getattr(self, a) for a in self._ARRAYS))


def _replace(st: Structure, **changes: Any) -> Structure:
    from dataclasses import replace

    return replace(st, **changes)


def _periods(model: NumericModel) -> np.ndarray:
    """:func:`period_of` of every parameter set (NaN where there is none): one division
    for all sets when each has a single frequency, as in every bundled model."""
    om = model.omegas
    if om.shape[1] == 1 and np.all(om[:, 0] != 0):
        return 2 * np.pi / np.abs(om[:, 0])
    out = np.full(len(model), np.nan)
    for k in range(len(model)):
        try:
            out[k] = period_of(om[k])
        except ParameterError:
            pass
    return out


def period_of(omegas: np.ndarray) -> float:
    """Common period of harmonic inputs of angular frequencies ``omegas`` (s).

    Raises
    ------
    ParameterError
        If there is no harmonic input, or the frequencies are incommensurate (a usage
        error: a steady state of such a model is not defined).
    """
    om = np.abs(np.asarray(omegas, dtype=float))
    om = om[om > 0]
    if om.size == 1 or (om.size and np.all(om == om[0])):
        return 2 * np.pi / float(om[0])
    if om.size == 0:
        raise ParameterError("the model has no harmonic input: a forced periodic steady "
                             "state needs one")
    base = om.min()
    denominators = []
    for w in om:
        frac = Fraction(float(w / base)).limit_denominator(64)
        if abs(float(frac) - w / base) > 1e-9 * w / base:
            raise ParameterError("the input frequencies are not commensurate: the forcing "
                                 "is not periodic")
        denominators.append(frac.denominator)
    lcm = int(np.lcm.reduce(denominators))
    return 2 * np.pi / base * lcm


@runtime_checkable
class ParametricModel(Protocol):
    """A model whose parameters are still free (``pwsys.load(...)``).

    Anything with these members is a model every analysis accepts: it turns
    parameter overrides into numeric models.
    """

    parameter_names: tuple[str, ...]

    def pack(self, overrides: Sequence[Mapping[str, float | str]]
             ) -> tuple[NumericModel, list[str | None]]:
        """The numeric model of every override set (row ``k`` for set ``k``) and, per
        set, why it is invalid (None: valid; an invalid set's arrays are not usable)."""
        ...

    def numeric(self, overrides: Mapping[str, float | str] | None = None) -> NumericModel:
        """The numeric model of one override set (raises ParameterError if invalid)."""
        ...


ModelLike = ParametricModel | NumericModel
T = TypeVar("T")


def exploring(model: ModelLike, compute: Callable[[], T]) -> T:
    """``compute()``; where a run of it enters a combination of a composed model that
    is not generated yet, the combination is generated and ``compute()`` runs again.

    The runs before that entry never left the generated part, which is the complete
    model's, so the result is the one the complete model gives. Every analysis that
    takes a model runs through here.

    Raises
    ------
    SimulationError
        If ``model`` is a packed :class:`NumericModel` (it cannot grow).
    """
    while True:
        try:
            return compute()
        except Unexplored as exc:
            explore = getattr(model, "explore", None)
            if explore is None:
                raise SimulationError(
                    f"a run entered combination {exc.mode} of a composed model, which was "
                    "not generated when this numeric model was packed: pass the loaded "
                    "model (pwsys.load), which generates combinations as runs reach them, or "
                    "pack it after model.explore_all()") from None
            explore(exc.mode)


def explores(analysis: Callable[..., T]) -> Callable[..., T]:
    """``analysis(model, ...)`` through :func:`exploring`."""

    @functools.wraps(analysis)
    def run(model: ModelLike, *args: Any, **kwargs: Any) -> T:
        return exploring(model, lambda: analysis(model, *args, **kwargs))

    return run


def numeric_model(model: ModelLike, params: Mapping[str, float | str] | None = None
                  ) -> NumericModel:
    """The numeric model of ``model`` with parameter overrides ``params`` (one set).

    ``model`` is a loaded model (``pwsys.load``) or a :class:`NumericModel` of one
    parameter set (then ``params`` must be empty).
    """
    if isinstance(model, NumericModel):
        if params:
            raise ParameterError("parameter overrides need the loaded model (pwsys.load(...)), "
                                 "not a NumericModel, whose parameters are fixed")
        return model.single()
    if isinstance(model, ParametricModel):
        return model.numeric(params)
    raise TypeError(f"expected a model from pwsys.load() or a NumericModel, not "
                    f"{type(model).__name__}")


def batch(model: ModelLike, overrides: Sequence[Mapping[str, float | str]]
          ) -> tuple[NumericModel, list[str | None]]:
    """The numeric models of many override sets, with their errors (see ParametricModel)."""
    if isinstance(model, NumericModel):
        raise ParameterError("a sweep needs the loaded model (pwsys.load(...)) to vary its "
                             "parameters, not a NumericModel")
    if isinstance(model, ParametricModel):
        return model.pack(overrides)
    raise TypeError(f"expected a model from pwsys.load() or a NumericModel, not "
                    f"{type(model).__name__}")
