"""The compiled fast path of a sweep chunk: every point in the kernel, no per-point model.

The chunk's parameter sets become arrays in one vectorised pass; each point
is then one kernel call for the period-map Newton iteration (continuing from
the previous orbit) and one for the orbit metrics. The steps are those of
:func:`pwsys.analysis.periodic.steady_state` with the compiled engine, so a
point gives the same result either way; a point the kernel cannot finish (no
convergence from the guess, an event loop, Zeno behaviour) is handed to
``steady_state`` itself, which has the integration fallback and period-n search.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..core.arrays import structure_of
from ..core.compiled import CompiledModelKernel, KernelRun, kernel_support
from ..core.engine import SimOptions
from ..errors import PwsysError
from .periodic import period_of, steady_state

WARMUP = 2  # periods from the initial state when there is no orbit to continue from


class Batch:
    """The kernel's arrays of many sweep points, built in one vectorised pass."""

    def __init__(self, model: Any, parameter: str, values: Sequence[float],
                 fixed: Mapping[str, float | str]):
        self.overrides = [{**fixed, parameter: float(v)} for v in values]
        P, self.errors = model.parameter_table(self.overrides)
        valid = [k for k, e in enumerate(self.errors) if e is None]
        self.structure = _structure(model, self.overrides[valid[0]]) if valid else None
        self.arrays = (model.arrays(P[:, valid], self.structure)
                       if self.structure is not None else None)
        self.column = {k: j for j, k in enumerate(valid)}
        self.supported = self.structure is not None or not valid

    def part(self, start: int, stop: int) -> Batch:
        """The points ``start:stop`` (a chunk)."""
        out = object.__new__(Batch)
        out.overrides = self.overrides[start:stop]
        out.errors = self.errors[start:stop]
        out.structure = self.structure
        out.arrays = self.arrays
        out.column = {k - start: j for k, j in self.column.items() if start <= k < stop}
        out.supported = self.supported
        return out


def compiled_chunk(model: Any, parameter: str, values: Sequence[float],
                   fixed: Mapping[str, float | str], n_max: int, tol: float,
                   progress: Callable[[int], None] | None = None,
                   point_type: Any = None, batch: Batch | None = None) -> list | None:
    """Sweep points of one chunk on the kernel, or None if the kernel does not cover the model.

    ``point_type`` is :class:`~pwsys.analysis.sweep.SweepPoint` (passed in to
    keep the modules acyclic); ``batch`` the chunk's part of a :class:`Batch`
    made for the whole sweep (else it is made here).
    """
    SweepPoint = point_type
    if batch is None:
        batch = Batch(model, parameter, values, fixed)
    if not batch.supported:
        return None
    errors, overrides, st, arrays, column = (batch.errors, batch.overrides, batch.structure,
                                             batch.arrays, batch.column)
    out = []
    guess: tuple[np.ndarray, int] | None = None
    for k, v in enumerate(values):
        if progress:
            progress(k)
        if errors[k] is not None:
            out.append(SweepPoint.failed(v, errors[k]))
            guess = None
            continue
        try:
            point, guess = _point(model, st, arrays.take(column[k]), overrides[k], float(v),
                                  guess, n_max, tol, SweepPoint)
        except PwsysError as exc:
            point, guess = SweepPoint.failed(v, str(exc)), None
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
            point, guess = SweepPoint.failed(v, f"{type(exc).__name__}: {exc}"), None
        out.append(point)
    if progress:
        progress(len(values))
    return out


_STRUCTURES: dict[int, tuple[Any, Any]] = {}


def _structure(model: Any, overrides: dict) -> Any:
    """The model's parameter-free structure if the kernel covers it, else None (cached:
    which outputs are quadratic and which conditions affine does not depend on values)."""
    hit = _STRUCTURES.get(id(model))
    if hit is None or hit[0] is not model:
        probe = model.instantiate(overrides)
        st = structure_of(probe) if kernel_support(probe) is None else None
        hit = _STRUCTURES[id(model)] = (model, st)
    return hit[1]


def _point(model: Any, st: Any, arrays: Any, overrides: dict, value: float,
           guess: tuple[np.ndarray, int] | None, n_max: int, tol: float, SweepPoint: Any
           ) -> tuple[Any, tuple[np.ndarray, int] | None]:
    ck = CompiledModelKernel(arrays)
    T = period_of(arrays.omegas[0])
    t0 = st.t0
    if guess is None:
        x, m = arrays.x0[0].copy(), st.initial_mode
        warm = ck.run(t0, t0 + WARMUP * T, x, m)
        if warm is not None:
            x, m = warm.final_state, warm.final_mode
            run, x, m, _, res = ck.shoot(t0, T, x, m, tol=tol)
        else:
            run = None
    else:
        run, x, m, _, res = ck.shoot(t0, T, guess[0], guess[1], tol=tol)
    if run is None:
        # The general path: the same first steps, then integration and period-n search.
        hm = model.instantiate(overrides)
        orbit = steady_state(hm, n_max=n_max, tol=tol, guess=guess,
                             options=SimOptions(max_events=200_000), engine="compiled")
        point = SweepPoint.from_orbit(value, orbit)
        nxt = (orbit.x0.copy(), hm.mode_index(orbit.mode0)) if orbit.converged else None
        return point, nxt
    return _from_run(ck, st, run, x, m, value, T, t0, SweepPoint), (x.copy(), m)


def _from_run(ck: CompiledModelKernel, st: Any, run: KernelRun, x: np.ndarray, m: int,
              value: float, T: float, t0: float, SweepPoint: Any) -> Any:
    """A sweep point from a converged period-1 orbit of the kernel."""
    n = st.n
    act = np.zeros(n, dtype=bool)
    for mode in run.visited_modes():
        act |= ck.moving[mode]
    act |= run.reset_moves()
    act &= ~st.cyclic
    J = run.jacobian[np.ix_(act, act)]
    mults = np.linalg.eigvals(J) if act.any() else np.zeros(0, dtype=complex)
    stable = bool(np.all(np.abs(mults) < 1.0)) if mults.size else True
    table = ck.stats(run, t0, t0 + T)
    names = list(st.state_names) + list(st.output_names)
    outputs = {name: {"max": float(table[0, i]), "min": float(table[1, i]),
                      "mean": float(table[2, i]), "rms": float(table[3, i])}
               for i, name in enumerate(names)}
    lo = np.clip(run.seg_t[:, 0], t0, t0 + T)
    hi = np.clip(run.seg_t[:, 1], t0, t0 + T)
    share = np.bincount(run.seg_mode, weights=hi - lo, minlength=st.n_modes) / T
    targets = st.rule_target[run.tr_rule]
    entries = np.bincount(targets, minlength=st.n_modes)
    return SweepPoint(
        value=value, converged=True, method="shooting", periods=1, stable=stable,
        transitions_per_period=float(len(run.tr_t)),
        entries_per_period={name: float(entries[i]) for i, name in enumerate(st.mode_names)},
        mode_fraction={name: float(share[i]) for i, name in enumerate(st.mode_names)},
        outputs=outputs, message="", x0=[float(v) for v in x], mode0=st.mode_names[m],
        engine="compiled")
