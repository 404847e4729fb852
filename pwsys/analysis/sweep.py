"""Frequency-response (parameter) sweeps of the periodic steady state.

Every point's numeric model is made in one vectorised pass
(``model.pack``); the points are cut into chunks of consecutive values, and
within a chunk each point continues from the orbits before it
(:func:`predict`). The chunks are the same whatever runs them -- this process,
local processes (``workers``) or a Dask cluster (any
``concurrent.futures.Executor``, e.g. ``Client.get_executor()``) -- so a sweep
gives identical results everywhere, and resumed from a checkpoint. Workers get
the chunk's :class:`~pwsys.core.numeric.NumericModel` (arrays, no symbols and no
file), so any model, also one built in Python, can be swept.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core import kernel
from ..core.numeric import ModelLike, NumericModel, batch
from ..core.options import (
    MAX_PERIODS,
    N_MAX,
    RETRY_PERIODS,
    SWEEP_CHUNK,
    SWEEP_MAX_EVENTS,
    TOL,
    SimOptions,
)
from ..errors import ParameterError, PwsysError
from .checkpoint import Checkpoint
from .orbit import OrbitGuess, PeriodicOrbit
from .shooting import PeriodMap
from .steady import check_search, find_orbit, period_map


@dataclass
class SweepPoint:
    """The steady state at one parameter value, flattened for tables and files.

    It keeps what the orbit's readers need: ``t0``, ``period``, ``x0`` and
    ``mode0`` run the orbit again exactly (``pwsys.simulate(model, t0 + period,
    t0=t0, x0=x0, mode=mode0)``), ``floquet_multipliers`` (``[re, im]`` pairs)
    say how it is stable, ``sequence`` its transitions over one orbit.
    """

    value: float
    converged: bool
    method: str
    periods: int | None
    stable: bool | None
    transitions_per_period: float
    entries_per_period: dict[str, float]
    mode_fraction: dict[str, float]
    outputs: dict[str, dict[str, float]]
    message: str = ""
    x0: list[float] | None = None
    mode0: str | None = None
    t0: float | None = None
    period: float | None = None
    floquet_multipliers: list[list[float]] = field(default_factory=list)
    sequence: list[str] = field(default_factory=list)
    iterations: int = 0
    residual: float = float("nan")

    @classmethod
    def from_orbit(cls, value: float, orbit: PeriodicOrbit) -> SweepPoint:
        """The one builder of a sweep point: from the orbit found there."""
        ok = orbit.converged
        return cls(value=float(value), converged=ok, method=orbit.method,
                   periods=orbit.periods, stable=orbit.stable,
                   transitions_per_period=orbit.transitions_per_period,
                   entries_per_period=orbit.entries_per_period(),
                   mode_fraction=dict(orbit.mode_fraction),
                   outputs={k: v.as_dict() for k, v in orbit.outputs.items()},
                   message=orbit.message,
                   x0=orbit.x0.tolist() if ok else None, mode0=orbit.mode0 if ok else None,
                   t0=float(orbit.t0) if ok else None, period=orbit.period,
                   floquet_multipliers=[[float(m.real), float(m.imag)]
                                        for m in orbit.floquet_multipliers],
                   sequence=list(orbit.sequence), iterations=orbit.iterations,
                   residual=float(orbit.residual))

    @classmethod
    def failed(cls, value: float, message: str) -> SweepPoint:
        return cls(value=float(value), converged=False, method="error", periods=None,
                   stable=None, transitions_per_period=float("nan"), entries_per_period={},
                   mode_fraction={}, outputs={}, message=message)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SweepPoint:
        """Inverse of :meth:`as_dict` (checkpoints, JSON)."""
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})

    def as_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass
class SweepResult:
    """A sweep over one parameter (one curve of a family)."""

    model: str
    parameter: str
    fixed: dict[str, float | str]
    points: list[SweepPoint] = field(default_factory=list)

    @property
    def values(self) -> np.ndarray:
        return np.array([p.value for p in self.points])

    def metric(self, output: str, stat: str) -> np.ndarray:
        """One statistic (max, min, mean, rms) of one output along the sweep (NaN if failed)."""
        return np.array([p.outputs.get(output, {}).get(stat, np.nan) for p in self.points])

    def as_dict(self) -> dict[str, Any]:
        return {"model": self.model, "parameter": self.parameter, "fixed": self.fixed,
                "points": [p.as_dict() for p in self.points]}


def predict(last: PeriodicOrbit | None, before: PeriodicOrbit | None, values: Sequence[float],
            i: int) -> PeriodicOrbit | OrbitGuess | None:
    """Newton's start at ``values[i]`` from the orbits at ``values[i-1]`` (``last``) and
    ``values[i-2]`` (``before``; None where there is none).

    After two orbits of the same structure (start mode, period, and the same
    transitions in the same order, at least one), their secant extrapolation in
    the swept value; else the last orbit as it is. An orbit without transitions
    is not extrapolated: a state its mode holds (a locked damper's position) is
    not unique, and moving it would move the sweep onto another orbit.
    """
    if last is None:
        return None
    if before is None or not len(last.sequence) or before.mode0 != last.mode0 \
            or before.periods != last.periods or before.sequence != last.sequence:
        return last
    dv = float(values[i - 1]) - float(values[i - 2])
    if dv == 0.0:
        return last
    r = (float(values[i]) - float(values[i - 1])) / dv
    return OrbitGuess(x0=last.x0 + r * (last.x0 - before.x0), mode0=last.mode0,
                      periods=last.periods or 1)


def run_chunk(model: NumericModel, values: Sequence[float], errors: Sequence[str | None],
              n_max: int = N_MAX, tol: float = TOL,
              progress: Callable[[int], None] | None = None) -> list[SweepPoint]:
    """Attracting steady states of consecutive points, each continuing from the orbits
    before it (an unstable orbit found on the way is not the response: the motion from the
    predicted start is followed to the attracting one).

    ``model`` holds one parameter set per value (row ``k`` for ``values[k]``);
    ``errors[k]`` says why a set is unusable. A top-level function, so that process
    pools and Dask workers can run it.
    """
    kernel.spectral_radii(model)  # one batched eigenvalue call for the chunk's rows
    options = SimOptions(max_events=SWEEP_MAX_EVENTS)
    failures = (PwsysError, ArithmeticError, ValueError, np.linalg.LinAlgError)
    out: list[SweepPoint] = []
    orbits: list[PeriodicOrbit | None] = []
    pmap: PeriodMap | None = None

    def solve(i: int, guess: PeriodicOrbit | OrbitGuess | None, max_periods: int
              ) -> PeriodicOrbit | str:
        nonlocal pmap
        try:
            nm = model[i]
            pmap = period_map(nm, options, like=pmap)
            return find_orbit(pmap, nm, n_max=n_max, tol=tol, attracting=True, guess=guess,
                              max_periods=max_periods)
        except failures as exc:
            # A failure at one point must not end a long sweep; the chain restarts.
            return str(exc) if isinstance(exc, PwsysError) else f"{type(exc).__name__}: {exc}"

    for i, v in enumerate(values):
        if progress:
            progress(i)
        found = errors[i] if errors[i] is not None else solve(
            i, predict(_at(orbits, i - 1), _at(orbits, i - 2), values, i), MAX_PERIODS)
        if isinstance(found, str):
            out.append(SweepPoint.failed(v, found))
            orbits.append(None)
            continue
        out.append(SweepPoint.from_orbit(v, found))
        orbits.append(found if found.converged else None)
    # A branch the forward pass could not enter (coexisting attractors: the motion from
    # the left does not settle) may be reached from the right: a point that found no orbit
    # next to one that did is tried again, continuing backwards.
    for i in range(len(values) - 2, -1, -1):
        if orbits[i] is not None or errors[i] is not None or out[i].method == "error" \
                or orbits[i + 1] is None:
            continue
        back = [values[min(i + 2, len(values) - 1)], values[i + 1], values[i]]
        found = solve(i, predict(orbits[i + 1], _at(orbits, i + 2), back, 2), RETRY_PERIODS)
        if not isinstance(found, str) and found.converged:
            out[i] = SweepPoint.from_orbit(values[i], found)
            orbits[i] = found
    if progress:
        progress(len(values))
    return out


def _at(orbits: list[PeriodicOrbit | None], i: int) -> PeriodicOrbit | None:
    return orbits[i] if 0 <= i < len(orbits) else None


def sweep(model: ModelLike, parameter: str, values: Sequence[float], *,
          params: Mapping[str, float | str] | None = None, workers: int = 1,
          executor: cf.Executor | None = None, chunk: int = SWEEP_CHUNK,
          n_max: int = N_MAX, tol: float = TOL,
          progress: Callable[[int, int], None] | None = None,
          checkpoint: Checkpoint | None = None, curve: int = 0,
          method: str | None = None) -> SweepResult:
    """Steady-state sweep of ``parameter`` over ``values``.

    Parameters
    ----------
    model : model from ``pwsys.load`` (or ``pwsys.build``)
        The model.
    parameter : str
        The parameter swept.
    values : sequence of float
        Its values, in sweep order (continuation follows this order).
    params : mapping, optional
        Other parameter overrides.
    workers : int
        Local processes (1: in this process).
    executor : concurrent.futures.Executor, optional
        Where to run chunks instead (e.g. ``dask.distributed.Client.get_executor()``).
    chunk : int
        Values per chunk.
    progress : callable, optional
        ``progress(done, total)`` as points finish.
    checkpoint : Checkpoint, optional
        Finished chunks are recorded there and skipped when already present.
    curve : int
        Index of this sweep in a family (the checkpoint key).
    method : str, optional
        ``solve_ivp`` method of a smoothed model.

    Returns
    -------
    SweepResult
        A point that failed carries its error in ``message``; the sweep goes on.
    """
    check_search(n_max, tol)
    fixed = dict(params or {})
    names = tuple(getattr(model, "parameter_names", ()))
    if parameter not in names:
        raise ParameterError(f"unknown parameter '{parameter}' (parameters: "
                             f"{', '.join(names)})")
    if parameter in fixed:
        raise ParameterError(f"parameter '{parameter}' is swept and fixed at once")
    vals = np.asarray(values, dtype=float).ravel()
    if not np.all(np.isfinite(vals)):
        raise ParameterError(f"the values of '{parameter}' must be finite")
    numeric, errors = batch(model, [{**fixed, parameter: float(v)} for v in vals])
    if method:
        numeric = numeric.with_solver(method=method)
    parts = [(i, min(i + chunk, len(vals))) for i in range(0, len(vals), chunk)]
    results: dict[int, list[SweepPoint]] = {}
    if checkpoint is not None:
        for k, (lo, hi) in enumerate(parts):
            saved = checkpoint.chunks.get((curve, k))
            if saved is not None and len(saved) == hi - lo:
                results[k] = [SweepPoint.from_dict(d) for d in saved]
    total = len(vals)
    done = sum(parts[k][1] - parts[k][0] for k in results)
    if progress and done:
        progress(done, total)

    def finish(k: int, points: list[SweepPoint]) -> None:
        nonlocal done
        results[k] = points
        if checkpoint is not None:
            checkpoint.add(curve, k, [p.as_dict() for p in points])
        done += len(points)
        if progress:
            progress(done, total)

    def task(k: int) -> tuple[NumericModel, list[float], list[str | None], int, float]:
        lo, hi = parts[k]
        return numeric[lo:hi], vals[lo:hi].tolist(), errors[lo:hi], n_max, tol

    todo = [k for k in range(len(parts)) if k not in results]
    if executor is None and workers <= 1:
        for k in todo:
            base = done
            tick = (lambda i, b=base: progress(b + i, total)) if progress else None
            finish(k, run_chunk(*task(k), progress=tick))
    else:
        _run_parallel(task, parts, vals, todo, workers, executor, finish)
    out = SweepResult(numeric.name, parameter, fixed)
    for k in range(len(parts)):
        out.points.extend(results[k])
    return out


def _run_parallel(task: Callable[[int], tuple], parts: list[tuple[int, int]], vals: np.ndarray,
                  todo: list[int], workers: int, executor: cf.Executor | None,
                  finish: Callable[[int, list[SweepPoint]], None]) -> None:
    """Run chunks on an executor; a dead local pool is restarted once, then reported."""
    attempts = 0
    while todo:
        own = None
        ex = executor
        if ex is None:
            own = ex = cf.ProcessPoolExecutor(max_workers=workers, initializer=_single_thread)
        futures = {ex.submit(run_chunk, *task(k)): k for k in todo}
        broken = False
        try:
            for fut in cf.as_completed(futures):
                k = futures[fut]
                try:
                    pts = fut.result()
                except cf.process.BrokenProcessPool:
                    broken = True
                    continue
                finish(k, pts)
                todo = [j for j in todo if j != k]
        except KeyboardInterrupt:
            if own is not None:
                own.shutdown(wait=False, cancel_futures=True)
            raise
        finally:
            if own is not None:
                own.shutdown(wait=True, cancel_futures=True)
        if not broken:
            return
        attempts += 1
        if attempts > 1 or executor is not None:
            for k in todo:
                lo, hi = parts[k]
                finish(k, [SweepPoint.failed(v, "a worker process died while computing this "
                                                "point") for v in vals[lo:hi]])
            return


def _single_thread() -> None:
    # Worker processes compute tiny matrices: threaded BLAS there only competes for cores.
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
