"""Frequency-response (parameter) sweeps of the periodic steady state.

Each point continues from the previous point's orbit. Work is cut into
chunks of consecutive values so that continuation still helps when the
chunks run in parallel: in local processes (``workers``) or on a Dask
cluster (any ``concurrent.futures.Executor``, e.g. ``Client.get_executor()``).
Workers rebuild the model from its YAML text (compiled models hold closures,
which do not pickle), once per process.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.engine import SimOptions
from ..core.threads import single_threaded_blas
from ..errors import PwsysError
from .checkpoint import Checkpoint
from .periodic import OrbitGuess, PeriodicOrbit, event_phases, fill_statistics, steady_state


@dataclass
class SweepPoint:
    """The steady state at one parameter value, flattened for tables."""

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
    x0: list[float] | None = None  # a point of the orbit (at the forcing phase t0) ...
    mode0: str | None = None  # ... and its mode: the orbit can be found again at once
    engine: str = ""  # the path that computed it ("compiled", "numpy", "smooth")

    @classmethod
    def from_orbit(cls, value: float, orbit: PeriodicOrbit) -> SweepPoint:
        modes = list(orbit.mode_fraction)
        return cls(value=float(value), converged=orbit.converged, method=orbit.method,
                   periods=orbit.periods, stable=orbit.stable,
                   transitions_per_period=orbit.transitions_per_period,
                   entries_per_period={m: orbit.entries_per_period(m) for m in modes},
                   mode_fraction=dict(orbit.mode_fraction),
                   outputs={k: v.as_dict() for k, v in orbit.outputs.items()},
                   message=orbit.message,
                   x0=[float(v) for v in orbit.x0] if orbit.converged else None,
                   mode0=orbit.mode0 if orbit.converged else None, engine=orbit.engine)

    @classmethod
    def failed(cls, value: float, message: str) -> SweepPoint:
        return cls(value=float(value), converged=False, method="error", periods=None,
                   stable=None, transitions_per_period=float("nan"), entries_per_period={},
                   mode_fraction={}, outputs={}, message=message)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SweepPoint:
        """Inverse of :meth:`as_dict` (checkpoints)."""
        return cls(**d)

    def as_dict(self) -> dict[str, Any]:
        return {"value": self.value, "converged": self.converged, "method": self.method,
                "periods": self.periods, "stable": self.stable,
                "transitions_per_period": self.transitions_per_period,
                "entries_per_period": self.entries_per_period,
                "mode_fraction": self.mode_fraction, "outputs": self.outputs,
                "message": self.message, "x0": self.x0, "mode0": self.mode0,
                "engine": self.engine}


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


_MODEL_CACHE: dict[tuple[str, str], Any] = {}


def _compiled(text: str, file: str) -> Any:
    from ..spec import loads  # the worker side of the spec layer

    key = (file, text)
    model = _MODEL_CACHE.get(key)
    if model is None:
        model = _MODEL_CACHE[key] = loads(text, file)
    return model


def run_chunk(text: str, file: str, parameter: str, values: Sequence[float],
              fixed: Mapping[str, float | str], n_max: int, tol: float,
              progress: Callable[[int], None] | None = None,
              method: str | None = None, engine: str = "auto",
              batch: Any = None) -> list[SweepPoint]:
    """Steady states for consecutive values, each continuing from the last.

    A top-level function so that process pools and Dask workers can run it.
    ``batch`` is the chunk's part of the compiled path's arrays when the
    caller made them for the whole sweep.
    """
    with single_threaded_blas():  # once for the chunk, not per point
        return _run_chunk(text, file, parameter, values, fixed, n_max, tol, progress, method,
                          engine, batch)


def _run_chunk(text: str, file: str, parameter: str, values: Sequence[float],
               fixed: Mapping[str, float | str], n_max: int, tol: float,
               progress: Callable[[int], None] | None, method: str | None, engine: str,
               batch: Any) -> list[SweepPoint]:
    model = _compiled(text, file)
    if engine != "numpy" and not method:
        from .compiled_sweep import compiled_chunk

        fast = compiled_chunk(model, parameter, values, fixed, n_max, tol, progress, SweepPoint,
                              batch)
        if fast is not None:
            return fast
    out: list[SweepPoint | None] = []
    done: list[tuple[int, float, Any, PeriodicOrbit]] = []  # statistics filled at the end
    guess: Any = None
    sets = [{**fixed, parameter: float(v)} for v in values]
    try:
        models: list[Any] = model.instantiate_many(sets)  # one vectorised pass for the chunk
    except (PwsysError, ArithmeticError, ValueError):
        models = [None] * len(sets)  # each point on its own below, with its own error
    for i, v in enumerate(values):
        if progress:
            progress(i)
        try:
            hm = models[i]
            if hm is None:
                hm = model.instantiate(sets[i])
            elif isinstance(hm, PwsysError):
                raise hm
            if method:
                hm.solver["method"] = method
            # The orbits' statistics are computed for the whole chunk in one batch below.
            orbit = steady_state(hm, n_max=n_max, tol=tol,
                                 guess=_predict(guess, values, i),
                                 options=SimOptions(max_events=200_000), engine=engine,
                                 stats=False)
        except PwsysError as exc:
            out.append(SweepPoint.failed(v, str(exc)))
            guess = None
            continue
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
            # A numerical failure at one point must not end a long sweep.
            out.append(SweepPoint.failed(v, f"{type(exc).__name__}: {exc}"))
            guess = None
            continue
        out.append(None)
        done.append((len(out) - 1, v, hm, orbit))
        # The chain restarts after any point without an orbit, so `previous` is values[i-1].
        guess = (orbit, guess[0] if guess else None) if orbit.converged else None
    errors: dict[int, str] = {}
    failures = (PwsysError, ArithmeticError, ValueError, np.linalg.LinAlgError)
    try:
        fill_statistics([(hm, orbit) for _, _, hm, orbit in done])
    except failures:
        for k, _, hm, orbit in done:  # the batch failed: each point alone, with its own error
            try:
                fill_statistics([(hm, orbit)])
            except PwsysError as exc:
                errors[k] = str(exc)
            except failures as exc:
                errors[k] = f"{type(exc).__name__}: {exc}"
    for k, v, _, orbit in done:
        out[k] = (SweepPoint.failed(v, errors[k]) if k in errors
                  else SweepPoint.from_orbit(v, orbit))
    if progress:
        progress(len(values))
    return out  # type: ignore[return-value]


def _predict(last: tuple[Any, Any] | None, values: Sequence[float], i: int) -> Any:
    """Newton's start at ``values[i]`` from the orbits at ``values[i-1]`` and ``values[i-2]``
    (``(orbit, previous)``; ``previous`` None where there is none).

    After two orbits of the same structure (start mode, period, and the same
    transitions in the same order) at consecutive points: their secant
    extrapolation in the swept value, of the start state and of the event
    phases (the last orbit's phases where extrapolated ones would leave the
    period or change the events' order), as an :class:`OrbitGuess` with that
    structure. Else the last orbit
    as it is. ``steady_state`` moves either onto the orbit of the structure
    carried.
    """
    if last is None:
        return None
    orbit, prev = last
    if prev is None or not orbit.transitions:
        return orbit
    same = (prev.mode0 == orbit.mode0 and prev.periods == orbit.periods
            and _sequence(prev) == _sequence(orbit))
    dv = float(values[i - 1]) - float(values[i - 2])
    if not same or dv == 0.0:
        return orbit
    r = (float(values[i]) - float(values[i - 1])) / dv
    x = orbit.x0 + r * (orbit.x0 - prev.x0)
    ph, ph_prev = np.array(event_phases(orbit)), np.array(event_phases(prev))
    phases = ph + r * (ph - ph_prev)
    if not (phases[0] > 0.0 and np.all(np.diff(phases) > 0) and phases[-1] < 1.0):
        phases = ph  # the extrapolation reorders the events or leaves the period
    return OrbitGuess(x0=x, mode0=orbit.mode0, transitions=tuple(orbit.transitions),
                      phases=tuple(phases.tolist()), periods=orbit.periods)


def _sequence(orbit: Any) -> list[tuple[str, str, str]]:
    return [(tr.source, tr.name, tr.target) for tr in orbit.transitions]


CHUNK = 32  # values per chunk: fixed, so results do not depend on the number of workers


def sweep(text: str, file: str, parameter: str, values: Sequence[float], *,
          fixed: Mapping[str, float | str] | None = None, workers: int = 1,
          executor: cf.Executor | None = None, chunk: int = CHUNK,
          n_max: int = 8, tol: float = 1e-10,
          progress: Callable[[int, int], None] | None = None,
          checkpoint: Checkpoint | None = None, curve: int = 0,
          method: str | None = None, engine: str = "auto") -> SweepResult:
    """Steady-state sweep of ``parameter`` over ``values`` for the model in ``text``.

    Values are cut into chunks of ``chunk`` consecutive values; within a
    chunk each point continues from the previous orbit. The chunks are the
    same whatever runs them, so a sweep gives identical results serially, on
    any number of processes, on a Dask cluster, or resumed from a checkpoint.

    Parameters
    ----------
    text, file : str
        The model's YAML text and its file name (for messages).
    parameter : str
        The parameter swept.
    values : sequence of float
        Its values, in sweep order (continuation follows this order).
    fixed : mapping, optional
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
        ``solve_ivp`` method for non-linear (smoothed) modes.
    engine : {"auto", "compiled", "numpy"}
        Passed to :func:`steady_state`; each point records the path that ran.

    Returns
    -------
    SweepResult
        A point that failed carries its error in ``message``; the sweep goes on.
    """
    fixed = dict(fixed or {})
    if parameter in fixed:
        raise PwsysError(f"parameter '{parameter}' is swept and fixed at once")
    model = _compiled(text, file)
    if parameter not in model.parameter_names:
        raise PwsysError(f"unknown parameter '{parameter}' (parameters: "
                         f"{', '.join(model.parameter_names)})")
    vals = np.asarray(values, dtype=float)
    if len(vals):
        model.parameters({**fixed, parameter: float(vals[0])})
    parts = [vals[i:i + chunk] for i in range(0, len(vals), chunk)]
    results: dict[int, list[SweepPoint]] = {}
    if checkpoint is not None:
        for k in range(len(parts)):
            saved = checkpoint.chunks.get((curve, k))
            if saved is not None and len(saved) == len(parts[k]):
                results[k] = [SweepPoint.from_dict(d) for d in saved]
    total = len(vals)
    done = sum(len(parts[k]) for k in results)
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

    todo = [k for k in range(len(parts)) if k not in results]
    if executor is None and workers <= 1:
        batch = None
        if engine != "numpy" and not method and todo:
            from .compiled_sweep import Batch

            batch = Batch(model, parameter, vals, fixed)  # all points' arrays in one pass
        for k in todo:
            base = done
            tick = (lambda i, b=base: progress(b + i, total)) if progress else None
            part = None if batch is None else batch.part(k * chunk, k * chunk + len(parts[k]))
            finish(k, run_chunk(text, file, parameter, parts[k].tolist(), fixed, n_max, tol,
                                progress=tick, method=method, engine=engine, batch=part))
    else:
        _run_parallel(text, file, parameter, parts, todo, fixed, n_max, tol, workers,
                      executor, finish, method, engine)
    out = SweepResult(model.name, parameter, fixed)
    for k in range(len(parts)):
        out.points.extend(results[k])
    return out


def _run_parallel(text: str, file: str, parameter: str, parts: list[np.ndarray],
                  todo: list[int], fixed: dict[str, float | str], n_max: int, tol: float,
                  workers: int, executor: cf.Executor | None,
                  finish: Callable[[int, list[SweepPoint]], None],
                  method: str | None = None, engine: str = "auto") -> None:
    """Run chunks on an executor; a dead worker pool is restarted once, then reported."""
    attempts = 0
    while todo:
        own = None
        ex = executor
        if ex is None:
            own = ex = cf.ProcessPoolExecutor(max_workers=workers, initializer=_single_thread)
        futures = {ex.submit(_chunk_task, text, file, parameter, parts[k].tolist(), fixed,
                             n_max, tol, None, method, engine): k for k in todo}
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
                finish(k, [SweepPoint.failed(v, "a worker process died while computing this "
                                                "point") for v in parts[k]])
            return


def _chunk_task(*args: Any) -> list[SweepPoint]:
    """What a worker runs: ``run_chunk`` looked up by name in the worker's module."""
    return run_chunk(*args)


def _single_thread() -> None:
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
