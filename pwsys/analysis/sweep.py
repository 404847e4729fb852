"""Frequency-response (parameter) sweeps of the periodic steady state.

Every point's numeric model is made in one vectorised pass
(``model.pack``); the points are cut into chunks of consecutive values, and
within a chunk each point continues from the orbits before it
(:func:`predict`), and runs of plain points go in one compiled call
(:mod:`.chain`). The chunks are the same whatever runs them -- this process,
local processes (``workers``) or a Dask cluster (any
``concurrent.futures.Executor``, e.g. ``Client.get_executor()``) -- so a sweep
gives identical results everywhere, and resumed from a checkpoint. Workers get
the chunk's :class:`~pwsys.core.numeric.NumericModel` (arrays, no symbols and no
file), so any model, also one built in Python, can be swept.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core import kernel
from ..core.numeric import ModelLike, NumericModel, batch, explores
from ..core.options import (
    MAX_EVENTS,
    MAX_PERIODS,
    N_MAX,
    OTHER_STARTS,
    POINT_MAX_WALL,
    RETRY_PERIODS,
    SWEEP_CHUNK,
    SWEEP_PACK,
    TOL,
    SimOptions,
)
from ..errors import ParameterError, PwsysError
from .chain import PlainRun, Seed, next_start
from .checkpoint import Checkpoint
from .orbit import OrbitGuess, PeriodicOrbit
from .shooting import PeriodMap, moving_states
from .stats import signal_terms
from .steady import check_search, find_orbit, period_map

NOT_COMPUTED = "not computed"
HTML_ROWS = 10  # points shown by a notebook  # the method of a point no worker finished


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
    other_start: bool = False

    @classmethod
    def from_orbit(cls, value: float, orbit: PeriodicOrbit) -> SweepPoint:
        """The one builder of a sweep point: from the orbit found there."""
        ok = orbit.converged
        mults = orbit.floquet_multipliers
        return cls(value=float(value), converged=ok, method=orbit.method,
                   periods=orbit.periods, stable=orbit.stable,
                   transitions_per_period=orbit.transitions_per_period,
                   entries_per_period=orbit.entries_per_period(),
                   mode_fraction=dict(orbit.mode_fraction),
                   outputs={k: {"max": v[0], "min": v[1], "mean": v[2], "rms": v[3]}
                            for k, v in orbit.outputs.items()},
                   message=orbit.message,
                   x0=orbit.x0.tolist() if ok else None, mode0=orbit.mode0 if ok else None,
                   t0=float(orbit.t0) if ok else None, period=orbit.period,
                   floquet_multipliers=[list(m) for m in zip(
                       mults.real.tolist(), mults.imag.tolist(), strict=True)],
                   sequence=list(orbit.sequence), iterations=orbit.iterations,
                   residual=float(orbit.residual), other_start=orbit.other_start)

    @classmethod
    def failed(cls, value: float, message: str, method: str = "error") -> SweepPoint:
        """A point without a result: its computation failed (``"error"``) or never ran
        (``"not computed"``)."""
        return cls(value=float(value), converged=False, method=method, periods=None,
                   stable=None, transitions_per_period=float("nan"), entries_per_period={},
                   mode_fraction={}, outputs={}, message=message)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SweepPoint:
        """Inverse of :meth:`as_dict` (checkpoints, JSON; ``x0`` a list or a map)."""
        fields = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        if isinstance(fields.get("x0"), Mapping):
            fields["x0"] = [float(v) for v in fields["x0"].values()]
        return cls(**fields)

    def as_dict(self, state_names: Sequence[str] | None = None) -> dict[str, Any]:
        """The point as plain data; with ``state_names``, ``x0`` as a map name -> value
        (as in the JSON of ``steady``), else a list in the model's state order."""
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        if state_names is not None and self.x0 is not None:
            out["x0"] = dict(zip(state_names, self.x0, strict=True))
        return out


@dataclass
class SweepResult:
    """A sweep over one parameter (one curve of a family)."""

    model: str
    parameter: str
    fixed: dict[str, float | str]
    points: list[SweepPoint] = field(default_factory=list)
    units: dict[str, str] = field(default_factory=dict)  # of parameters, states, ...
    state_names: tuple[str, ...] = ()  # the keys of the points' x0 in as_dict

    @property
    def values(self) -> np.ndarray:
        return np.array([p.value for p in self.points])

    def metric(self, output: str, stat: str) -> np.ndarray:
        """One statistic (max, min, mean, rms) of one output along the sweep (NaN if failed)."""
        return np.array([p.outputs.get(output, {}).get(stat, np.nan) for p in self.points])

    def as_dict(self) -> dict[str, Any]:
        return {"model": self.model, "parameter": self.parameter, "fixed": self.fixed,
                "units": self.units,
                "points": [p.as_dict(self.state_names or None) for p in self.points]}

    def to_pandas(self) -> Any:
        """One row per point (a ``pandas.DataFrame``, needs pandas): the swept value,
        whether and how an orbit was found, its period and stability, then ``<name>_max``
        ... ``<name>_rms`` of every state and output; units in ``attrs["units"]``."""
        from ..core.frames import frame, stat_columns

        pts = self.points
        cols: dict[str, Any] = {
            self.parameter: [p.value for p in pts],
            "converged": [p.converged for p in pts], "method": [p.method for p in pts],
            "periods": [p.periods for p in pts], "stable": [p.stable for p in pts],
            "other_start": [p.other_start for p in pts],
            "transitions_per_period": [p.transitions_per_period for p in pts],
            "t0": [p.t0 for p in pts], "period": [p.period for p in pts],
            **stat_columns(pts)}
        return frame(cols, model=self.model, units=self.units, index=self.parameter)

    def to_xarray(self) -> Any:
        """The sweep as an ``xarray.Dataset`` over the swept parameter, every statistic
        with its unit, the model and the fixed parameters as attributes (needs xarray and
        pandas)."""
        from ..core.frames import dataset

        ds = dataset(self.to_pandas())
        ds.attrs.update({f"fixed.{k}": v for k, v in self.fixed.items()})
        return ds

    def _repr_html_(self) -> str:
        from ..core.frames import html_summary

        first = self.points[:HTML_ROWS]
        rows = [[p.value, p.converged, p.periods, p.stable, p.transitions_per_period]
                for p in first]
        return html_summary(repr(self), [self.parameter, "converged", "periods", "stable",
                                         "transitions per period"], rows,
                            len(self.points) - len(first))

    def __repr__(self) -> str:  # (the points one by one are ~2 kB each)
        pts = self.points
        span = f"{pts[0].value:g} to {pts[-1].value:g}" if pts else "no values"
        ok = sum(p.converged for p in pts)
        unstable = sum(p.converged and p.stable is False for p in pts)
        return (f"SweepResult(model={self.model!r}, parameter={self.parameter!r}, "
                f"{len(pts)} points from {span}: {ok} periodic"
                + (f" ({unstable} unstable)" if unstable else "")
                + f", fixed={self.fixed!r})")


def predict(last: Seed | None, before: Seed | None, values: Sequence[float], i: int,
            mode_names: Sequence[str]) -> OrbitGuess | None:
    """Newton's start at ``values[i]`` from the orbits at ``values[i-1]`` (``last``) and
    ``values[i-2]`` (``before``; None where there is none): the one predictor,
    :func:`~.chain.next_start` (a secant after two orbits of the same structure)."""
    if last is None:
        return None
    x = np.empty_like(last.x0)
    other = before if before is not None else last
    mode = next_start(last.x0, last.mode, last.periods, last.rules, True, other.x0,
                      other.mode, other.periods, other.rules, before is not None,
                      float(values[i]), float(values[i - 1]),
                      float(values[i - 2]) if i >= 2 else float("nan"), x)
    return OrbitGuess(x0=x, mode0=mode_names[mode], periods=last.periods)


def run_chunk(model: NumericModel, values: Sequence[float], errors: Sequence[str | None],
              n_max: int = N_MAX, tol: float = TOL, max_wall: float | None = POINT_MAX_WALL,
              max_events: int = MAX_EVENTS, starts: int = OTHER_STARTS,
              progress: Callable[[int], None] | None = None) -> list[SweepPoint]:
    """Attracting steady states of consecutive points, each continuing from the orbits
    before it (an unstable orbit found on the way is not the response: the motion from the
    predicted start is followed to the attracting one; where it does not settle, Newton
    from ``starts`` other starts looks for a coexisting stable orbit, which the next
    points continue).

    Runs of plain points (Newton converges from the prediction to a stable isolated
    period-1 orbit) go in one compiled call (:class:`~.chain.PlainRun`); every other
    point is searched by :func:`~.steady.find_orbit` from the same start.

    ``model`` holds one parameter set per value (row ``k`` for ``values[k]``);
    ``errors[k]`` says why a set is unusable. A top-level function, so that process
    pools and Dask workers can run it.
    """
    options = SimOptions(max_events=max_events)
    plain = None
    if derive(model, options) and not model.smooth and not model.structure.general_signals:
        plain = PlainRun(model, options, values, [e is None for e in errors], tol)
    names = model.mode_names
    out: list[SweepPoint] = []
    orbits: list[Seed | None] = []
    pmap: PeriodMap | None = None

    def solve(i: int, guess: OrbitGuess | None, max_periods: int,
              others: int) -> PeriodicOrbit | str:
        nonlocal pmap
        try:
            nm = model[i]
            pmap = period_map(nm, options, like=pmap)
            return find_orbit(pmap, nm, n_max=n_max, tol=tol, attracting=True, guess=guess,
                              max_periods=max_periods, starts=others, max_wall=max_wall)
        except FAILURES as exc:
            # A failure at one point must not end a long sweep; the chain restarts.
            return str(exc) if isinstance(exc, PwsysError) else f"{type(exc).__name__}: {exc}"

    i = 0
    while i < len(values):
        if progress:
            progress(i)
        if plain is not None and errors[i] is None:
            stop = plain.run(i, _at(orbits, i - 1), _at(orbits, i - 2))
            for k, (orbit, seed) in enumerate(plain.orbits(i, stop), start=i):
                out.append(SweepPoint.from_orbit(values[k], orbit))
                orbits.append(seed)
            i = stop
            if i == len(values):
                break
        v = values[i]
        found = errors[i] if errors[i] is not None else solve(
            i, predict(_at(orbits, i - 1), _at(orbits, i - 2), values, i, names),
            MAX_PERIODS, starts)
        if isinstance(found, str):
            out.append(SweepPoint.failed(v, found))
            orbits.append(None)
        else:
            out.append(SweepPoint.from_orbit(v, found))
            orbits.append(Seed.of(found, model) if found.converged else None)
        i += 1
    # A branch the forward pass could not enter (coexisting attractors: the motion from
    # the left does not settle) may be reached from the right: a point that found no orbit
    # next to one that did is tried again, continuing backwards.
    for i in range(len(values) - 2, -1, -1):
        if orbits[i] is not None or errors[i] is not None or out[i].method == "error" \
                or orbits[i + 1] is None:
            continue
        back = [values[min(i + 2, len(values) - 1)], values[i + 1], values[i]]
        found = solve(i, predict(orbits[i + 1], _at(orbits, i + 2), back, 2, names),
                      RETRY_PERIODS, 0)
        if not isinstance(found, str) and found.converged:
            out[i] = SweepPoint.from_orbit(values[i], found)
            orbits[i] = Seed.of(found, model)
    if progress:
        progress(len(values))
    return out


FAILURES = (PwsysError, ArithmeticError, ValueError, np.linalg.LinAlgError)
AHEAD = 2  # chunks submitted per worker ahead of those running
CLUSTER_WORKERS = 32  # workers assumed of an executor given (a Dask cluster)


def derive(model: NumericModel, options: SimOptions) -> bool:
    """Derive what every point needs for all the model's rows at once, each in one batched
    call, kept with the model and its subsets: spectral radii, steps and guard ladders,
    forcing periods, moving states, the signals' terms. False if the rows cannot be
    derived together (then each point derives its own, and fails alone)."""
    try:
        kernel.steps_of(model, options.h_max)
        model.forcing_periods()
        moving_states(model)
        signal_terms(model)
    except FAILURES:
        return False
    return True


def _at(orbits: list[Seed | None], i: int) -> Seed | None:
    return orbits[i] if 0 <= i < len(orbits) else None


@explores
def sweep(model: ModelLike, parameter: str, values: Sequence[float], *,
          params: Mapping[str, float | str] | None = None, workers: int = 1,
          executor: cf.Executor | None = None, chunk: int = SWEEP_CHUNK,
          n_max: int = N_MAX, tol: float = TOL,
          progress: Callable[[int, int], None] | None = None,
          checkpoint: Checkpoint | None = None, curve: int = 0,
          method: str | None = None, max_wall: float | None = POINT_MAX_WALL,
          max_events: int = MAX_EVENTS, starts: int = OTHER_STARTS) -> SweepResult:
    """Steady-state sweep of ``parameter`` over ``values``.

    Parameters
    ----------
    model : model from ``pwsys.load`` (or ``pwsys.build``)
        The model.
    parameter : str
        The parameter swept.
    values : sequence of float
        Its values, in sweep order: within a chunk each point continues from the orbits
        before it; every chunk starts from the model's initial state (so that chunks
        run anywhere, in any order). For a sweep that must stay on one branch (an up- or
        down-sweep through hysteresis) pass ``chunk=len(values)``.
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
    max_wall : float or None
        Wall-clock bound of each point's search in seconds (default 60; None: none);
        a point past it fails with a message naming the bound, the sweep goes on.
    max_events : int
        Transitions allowed per period map.
    starts : int
        Other starts tried (Newton, every period up to ``n_max``) at a point where the
        motion does not settle (0: none); see :func:`~pwsys.steady_state`.

    Returns
    -------
    SweepResult
        A point that failed carries its error in ``message``; the sweep goes on.
    """
    check_search(n_max, tol, max_wall, max_events, starts)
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
    local = executor is None and workers <= 1
    packs = _Packs(model, [{**fixed, parameter: float(v)} for v in vals], chunk, method,
                   SimOptions(max_events=max_events) if local else None)
    parts = [(i, min(i + chunk, len(vals))) for i in range(0, len(vals), chunk)]
    results: dict[int, list[SweepPoint]] = {}
    if checkpoint is not None:
        for k, (lo, hi) in enumerate(parts):
            saved = checkpoint.chunks.get((curve, k))
            # A chunk is taken only if it holds exactly this chunk's values.
            if saved is not None and [d.get("value") for d in saved] == vals[lo:hi].tolist():
                results[k] = [SweepPoint.from_dict(d) for d in saved]
    total = len(vals)
    done = sum(parts[k][1] - parts[k][0] for k in results)
    if progress and done:
        progress(done, total)

    def finish(k: int, points: list[SweepPoint]) -> None:
        nonlocal done
        results[k] = points
        if checkpoint is not None and not any(p.method == NOT_COMPUTED for p in points):
            checkpoint.add(curve, k, [p.as_dict() for p in points])
        done += len(points)
        if progress:
            progress(done, total)

    def task(k: int) -> tuple:
        lo, hi = parts[k]
        sets, errors = packs.chunk(lo, hi)
        return (sets, vals[lo:hi].tolist(), errors, n_max, tol, max_wall, max_events, starts)

    todo = [k for k in range(len(parts)) if k not in results]
    if local:
        for k in todo:
            base = done
            tick = (lambda i, b=base: progress(b + i, total)) if progress else None
            finish(k, run_chunk(*task(k), progress=tick))
    else:
        _run_parallel(task, parts, vals, todo, workers, executor, finish)
    st = packs.structure()
    out = SweepResult(st.name, parameter, fixed, units=dict(st.units),
                      state_names=st.state_names)
    for k in range(len(parts)):
        out.points.extend(results[k])
    return out


class _Packs:
    """A sweep's parameter sets packed a block of whole chunks at a time (a block's
    arrays are tens of MB; a long sweep's all at once would be GB), the block in use kept.

    ``derived``: the options of the period maps when the chunks run in this process:
    what every point needs is then derived once per block (:func:`derive`)."""

    def __init__(self, model: ModelLike, overrides: list[dict[str, Any]], chunk: int,
                 method: str | None, derived: SimOptions | None):
        self.model, self.overrides, self.method, self.derived = model, overrides, method, \
            derived
        self.size = max(1, SWEEP_PACK // chunk) * chunk  # whole chunks per block
        self.block: tuple[int, NumericModel, list[str | None]] | None = None

    def chunk(self, lo: int, hi: int) -> tuple[NumericModel, list[str | None]]:
        """The sets ``lo:hi`` (one chunk: within one block) and their errors."""
        start = lo - lo % self.size
        if self.block is None or self.block[0] != start:
            sets, errors = batch(self.model, self.overrides[start:start + self.size])
            if self.method:
                sets = sets.with_solver(method=self.method)
            if self.derived is not None:
                derive(sets, self.derived)
            self.block = (start, sets, errors)
        start, sets, errors = self.block
        return sets[lo - start:hi - start], errors[lo - start:hi - start]

    def structure(self) -> Any:
        """The model's structure (names and units of the results)."""
        if self.block is None:
            return batch(self.model, self.overrides[:1])[0].structure
        return self.block[1].structure


def _run_parallel(task: Callable[[int], tuple], parts: list[tuple[int, int]], vals: np.ndarray,
                  todo: list[int], workers: int, executor: cf.Executor | None,
                  finish: Callable[[int, list[SweepPoint]], None]) -> None:
    """Run chunks on an executor. When a local worker dies the whole pool breaks, so the
    chunks left are run again one process each: a chunk that kills its process again is
    reported "not computed", and takes no other chunk with it."""
    own = None
    ex = executor
    if ex is None:
        own = ex = worker_pool(min(workers, len(todo)))  # no more processes than chunks
    # Chunks are submitted as others finish, a few per worker ahead (a submitted chunk
    # holds its arrays until it runs: all at once would hold the whole sweep's).
    ahead = AHEAD * (workers if executor is None else CLUSTER_WORKERS)
    left = list(todo)
    pending = list(todo)
    running: dict[cf.Future, int] = {}
    try:
        while pending or running:
            while pending and len(running) < ahead:
                try:
                    running[ex.submit(run_chunk, *task(pending[0]))] = pending[0]
                except cf.process.BrokenProcessPool:
                    pending = []  # (what is left is run again below)
                    break
                pending.pop(0)
            if not running:
                break
            finished, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                k = running.pop(fut)
                try:
                    pts = fut.result()
                except cf.process.BrokenProcessPool:
                    pending = []
                    continue
                finish(k, pts)
                left.remove(k)
    except KeyboardInterrupt:
        if own is not None:
            own.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        if own is not None:
            own.shutdown(wait=True, cancel_futures=True)
    if not left:
        return
    if executor is not None:  # a remote cluster's lost work is not retried here
        for k in left:
            finish(k, _not_computed(vals, parts[k], "its worker was lost"))
        return
    _run_isolated(task, parts, vals, left, workers, finish)


def _run_isolated(task: Callable[[int], tuple], parts: list[tuple[int, int]], vals: np.ndarray,
                  todo: list[int], workers: int,
                  finish: Callable[[int, list[SweepPoint]], None]) -> None:
    """Each chunk in a process of its own, ``workers`` at a time."""
    pending = list(todo)
    running: dict[cf.Future, tuple[int, cf.ProcessPoolExecutor]] = {}
    try:
        while pending or running:
            while pending and len(running) < workers:
                k = pending.pop(0)
                pool = worker_pool(1)
                running[pool.submit(run_chunk, *task(k))] = (k, pool)
            done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                k, pool = running.pop(fut)
                try:
                    pts = fut.result()
                except cf.process.BrokenProcessPool:
                    pts = _not_computed(vals, parts[k], "its worker process died twice")
                pool.shutdown(wait=True)
                finish(k, pts)
    finally:
        for _, pool in running.values():
            pool.shutdown(wait=False, cancel_futures=True)


def worker_pool(workers: int) -> cf.ProcessPoolExecutor:
    """Local worker processes for sweep chunks (they die with this process)."""
    return cf.ProcessPoolExecutor(max_workers=max(1, workers), initializer=_worker_init,
                                  initargs=(os.getpid(),))


def _not_computed(vals: np.ndarray, part: tuple[int, int], why: str) -> list[SweepPoint]:
    lo, hi = part
    return [SweepPoint.failed(v, f"not computed: {why} while computing this chunk",
                              method=NOT_COMPUTED) for v in vals[lo:hi]]


def _worker_init(parent: int) -> None:
    # Worker processes compute tiny matrices: threaded BLAS there only competes for cores.
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    # A worker dies with its parent (kill -9 of the sweep leaves no orphans): SIGTERM at
    # the parent's death (Linux), with the default action (not a handler the parent's
    # command line installed, which a running chunk would swallow).
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PDEATHSIG
        if os.getppid() != parent:  # the parent died before the call above
            os._exit(1)
