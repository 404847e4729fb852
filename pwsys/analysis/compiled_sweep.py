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
from ..core.compiled import kernel_support, spectral_radius
from ..core.engine import SimOptions
from ..errors import PwsysError
from .periodic import period_of, steady_state

WARMUP = 2  # periods from the initial state when there is no orbit to continue from
MAX_NEWTON = 12  # as steady_state's default
MAX_ITERATIONS = 32  # transitions at one instant (SimOptions.max_iterations)


class Batch:
    """The kernel's arrays of many sweep points, built in one vectorised pass."""

    def __init__(self, model: Any, parameter: str, values: Sequence[float],
                 fixed: Mapping[str, float | str]):
        self.overrides = [{**fixed, parameter: float(v)} for v in values]
        P, self.errors = model.parameter_table(self.overrides)
        errors = self.errors
        self.structure = None
        for k in range(len(errors)):
            if errors[k] is None:
                try:
                    self.structure = _structure(model, self.overrides[k])
                    break
                except PwsysError as exc:  # e.g. a flow that is not finite at this point
                    errors[k] = str(exc)
        valid = [k for k, e in enumerate(errors) if e is None]
        self.arrays = None
        if self.structure is not None and valid:
            arrays = model.arrays(P[:, valid], self.structure)
            # What instantiate refuses, per point: a flow or initial state that is not finite.
            bad_flow = ~np.isfinite(arrays.M).all(axis=(2, 3))
            bad_x0 = ~np.isfinite(arrays.x0).all(axis=1)
            bad = bad_flow.any(axis=1) | bad_x0
            keep = np.flatnonzero(~bad).tolist()
            for j in np.flatnonzero(bad).tolist():
                k = valid[j]
                if bad_flow[j].any():
                    name = self.structure.mode_names[int(np.argmax(bad_flow[j]))]
                    errors[k] = (f"mode {name}: the flow is not finite for these parameters "
                                 "(a division by zero?)")
                else:
                    errors[k] = "the initial state is not finite for these parameters"
            self.arrays = (arrays if len(keep) == len(valid)
                           else arrays.take(np.array(keep, dtype=np.int64)))
            valid = [valid[j] for j in keep]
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
    K = len(values)
    col = np.full(K, -1, dtype=np.int64)
    periods = np.zeros(K)
    om = arrays.omegas if arrays is not None else np.zeros((0, 0))
    single = om.shape[1] == 1 and bool(np.all(om[:, 0] != 0))  # one harmonic input
    for k, j in column.items():
        try:
            periods[k] = 2 * np.pi / abs(om[j, 0]) if single else period_of(om[j])
            col[k] = j
        except PwsysError as exc:
            errors[k] = str(exc)
    res = _Results(K, st)
    out: list = [None] * K
    guess: tuple[np.ndarray, int] | None = None
    k = 0
    while k < K:
        if progress:
            progress(k)
        stop, code = _kernel_loop(k, col, periods, arrays, st, tol, guess, res,
                                  np.asarray(values, dtype=float))
        restart = None
        rows = _Rows(res, k, stop, st, periods)
        for i in range(k, stop):
            try:
                out[i] = _point_from_arrays(rows, i - k, float(values[i]))
            except (PwsysError, ArithmeticError, ValueError) as exc:
                out[i] = SweepPoint.failed(values[i], f"{type(exc).__name__}: {exc}"
                                           if not isinstance(exc, PwsysError) else str(exc))
                restart = i + 1  # continuation breaks here, as in the general path
                break
        if restart is not None:
            k, guess = restart, None
            continue
        if stop > k:
            guess = (res.x[stop - 1].copy(), int(res.mode[stop - 1]))
        if stop >= K:
            break
        # Point `stop`: invalid, or the kernel could not finish it -> the general path.
        if errors[stop] is not None:
            out[stop], guess = SweepPoint.failed(values[stop], errors[stop]), None
        else:
            try:
                out[stop], guess = _point(model, overrides[stop], float(values[stop]), guess,
                                          n_max, tol, SweepPoint)
            except PwsysError as exc:
                out[stop], guess = SweepPoint.failed(values[stop], str(exc)), None
            except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
                out[stop] = SweepPoint.failed(values[stop], f"{type(exc).__name__}: {exc}")
                guess = None
        k = stop + 1
    if progress:
        progress(K)
    return out


class _Results:
    """Per-point outputs of the kernel's sweep loop."""

    def __init__(self, K: int, st: Any):
        n, nm = st.n, st.n_modes
        n_sig = n + len(st.output_names)
        self.x = np.zeros((K, n))
        self.mode = np.zeros(K, dtype=np.int64)
        self.stats = np.zeros((K, 4, n_sig))
        self.jac = np.zeros((K, n, n))
        self.act = np.zeros((K, n), dtype=np.bool_)
        self.n_tr = np.zeros(K, dtype=np.int64)
        self.entries = np.zeros((K, nm), dtype=np.int64)
        self.share = np.zeros((K, nm))
        self.iters = np.zeros(K)


def _kernel_loop(start: int, col: np.ndarray, periods: np.ndarray, a: Any, st: Any,
                 tol: float, guess: tuple[np.ndarray, int] | None, res: _Results,
                 values: np.ndarray) -> tuple[int, int]:
    from ..core import kernel

    gx = np.zeros(st.n) if guess is None else np.asarray(guess[0], dtype=float)
    gm = 0 if guess is None else int(guess[1])
    stop, code = kernel.sweep_points(
        start, col, periods, _rhos(a), a.M, a.guards, a.signal_rows, a.signal_quads, a.resets,
        a.cond_rows, a.omegas, a.x0, st.n_guards, st.rule_ptr, st.rule_guard,
        st.rule_direction, st.rule_target, st.cond_ptr, st.cond_strict, st.want, st.kind,
        st.cyclic, st.n, st.initial_mode, st.t0, tol, MAX_NEWTON, MAX_ITERATIONS, WARMUP,
        guess is not None, gx, gm, values, res.x, res.mode, res.stats, res.jac, res.act,
        res.n_tr, res.entries, res.share, res.iters)
    return int(stop), int(code)


def _rhos(a: Any) -> np.ndarray:
    """Spectral radii of the physical blocks, (K, nm), cached on ``a``. A mode whose block
    is the same at every point (a sweep of a forcing parameter) costs one eigenvalue problem."""
    rho = getattr(a, "_rho_cache", None)
    if rho is None:
        K, nm = a.M.shape[:2]
        n = a.structure.n
        none = np.zeros(0)
        rho = np.zeros((K, nm))
        for i in range(nm):
            blocks = a.M[:, i, :n, :n]
            if K and (blocks == blocks[0]).all():
                rho[:, i] = spectral_radius(blocks[0], n, none)
            else:
                rho[:, i] = [spectral_radius(b, n, none) for b in blocks]
        object.__setattr__(a, "_rho_cache", rho)
    return rho


class _Rows:
    """The kernel's results for points ``lo:hi`` as plain Python values, converted in bulk
    (one numpy pass over the chunk instead of a dozen small array calls per point)."""

    def __init__(self, res: _Results, lo: int, hi: int, st: Any, periods: np.ndarray):
        T = periods[lo:hi, None]
        table = res.stats[lo:hi].copy()
        table[:, 2] /= T
        table[:, 3] = np.sqrt(np.maximum(table[:, 3] / T, 0.0))
        stable = _stable(res.jac[lo:hi], res.act[lo:hi])
        self.names = list(st.state_names) + list(st.output_names)
        self.mode_names = list(st.mode_names)
        self.stable = stable.tolist()
        self.stats = table.tolist()
        self.x = res.x[lo:hi].tolist()
        self.mode = res.mode[lo:hi].tolist()
        self.n_tr = res.n_tr[lo:hi].astype(float).tolist()
        self.entries = res.entries[lo:hi].astype(float).tolist()
        self.share = res.share[lo:hi].tolist()


def _stable(jac: np.ndarray, act: np.ndarray) -> np.ndarray:
    """Whether every Floquet multiplier (eigenvalue of the active block of each period map's
    Jacobian) lies inside the unit circle: one batched call per active set."""
    stable = np.ones(len(act), dtype=bool)
    todo = np.ones(len(act), dtype=bool)
    broken = ~np.isfinite(jac).all(axis=(1, 2))  # no multipliers to speak of: not stable
    stable[broken] = False
    todo[broken] = False
    while todo.any():
        pattern = act[int(np.argmax(todo))]
        pick = todo & (act == pattern).all(axis=1)
        todo &= ~pick
        idx = np.flatnonzero(pattern)
        if idx.size:
            block = (jac if pick.all() else jac[pick])[:, idx][:, :, idx]
            stable[pick] = (np.abs(np.linalg.eigvals(block)) < 1.0).all(axis=1)
    return stable


def _point_from_arrays(rows: _Rows, j: int, value: float) -> Any:
    """The sweep point of row ``j`` of a chunk's kernel results (a period-1 orbit)."""
    from .sweep import SweepPoint

    mx, mn, mean, rms = rows.stats[j]
    outputs = {name: {"max": mx[i], "min": mn[i], "mean": mean[i], "rms": rms[i]}
               for i, name in enumerate(rows.names)}
    return SweepPoint(
        value=value, converged=True, method="shooting", periods=1, stable=rows.stable[j],
        transitions_per_period=rows.n_tr[j],
        entries_per_period=dict(zip(rows.mode_names, rows.entries[j], strict=True)),
        mode_fraction=dict(zip(rows.mode_names, rows.share[j], strict=True)),
        outputs=outputs, message="", x0=rows.x[j], mode0=rows.mode_names[rows.mode[j]],
        engine="compiled")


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


def _point(model: Any, overrides: dict, value: float,
           guess: tuple[np.ndarray, int] | None, n_max: int, tol: float, SweepPoint: Any
           ) -> tuple[Any, tuple[np.ndarray, int] | None]:
    """The general path for one point: ``steady_state`` with the compiled engine (its maps
    still run in the kernel; integration fallback and period-n search in Python)."""
    hm = model.instantiate(overrides)
    orbit = steady_state(hm, n_max=n_max, tol=tol, guess=guess,
                         options=SimOptions(max_events=200_000), engine="compiled")
    point = SweepPoint.from_orbit(value, orbit)
    nxt = (orbit.x0.copy(), hm.mode_index(orbit.mode0)) if orbit.converged else None
    return point, nxt
