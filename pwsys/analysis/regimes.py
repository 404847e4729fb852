"""Regime maps: the steady state on a grid of two parameters, classified by its structure.

Each row (a value of the second parameter) is a sweep of the first, continuing
from point to point (:func:`~pwsys.analysis.sweep.sweep`, with its chunks, workers
and executors). Every point is classified by its orbit's transition sequence up to
rotation (and its period): pure stick, one slip per cycle, two slips, negative slip
present, period-n... each distinct structure one class; points with no periodic
orbit and failed points have classes of their own.
"""

from __future__ import annotations

import concurrent.futures as cf
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.numeric import ModelLike, explores
from ..core.options import N_MAX, OTHER_STARTS, TOL
from ..errors import ParameterError
from .continuation import canonical
from .sweep import NOT_COMPUTED, SweepPoint, SweepResult, sweep, worker_pool

NOT_PERIODIC, FAILED = "not periodic", "failed"
ROWS_AT_ONCE = 8  # rows whose chunks are queued on the workers at once


@dataclass
class Regime:
    """One class of the map: a periodic structure (or no orbit)."""

    id: int
    label: str
    periods: int | None
    sequence: list[str]

    def as_dict(self) -> dict[str, Any]:
        return {"id": self.id, "label": self.label, "periods": self.periods,
                "sequence": self.sequence}


@dataclass
class RegimeMap:
    """The classes of the steady state over ``values`` x ``values2``."""

    model: str
    parameter: str
    parameter2: str
    fixed: dict[str, float | str]
    values: list[float]
    values2: list[float]
    regimes: list[Regime] = field(default_factory=list)
    grid: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=int))  # (M, N)
    stable: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))
    transitions: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    units: dict[str, str] = field(default_factory=dict)

    def to_pandas(self) -> Any:
        """The map in long form (a ``pandas.DataFrame``, needs pandas): one row per grid
        point with both parameters, the regime's id and label, stability and
        transitions per period."""
        from ..core.frames import frame

        ij = [(i, j) for i in range(len(self.values2)) for j in range(len(self.values))]
        labels = {r.id: r.label for r in self.regimes}
        cols = {self.parameter: [self.values[j] for _, j in ij],
                self.parameter2: [self.values2[i] for i, _ in ij],
                "regime": [int(self.grid[i, j]) for i, j in ij],
                "label": [labels[int(self.grid[i, j])] for i, j in ij],
                "stable": [bool(self.stable[i, j]) for i, j in ij],
                "transitions_per_period": [float(self.transitions[i, j]) for i, j in ij]}
        return frame(cols, model=self.model, units=self.units)

    def as_dict(self) -> dict[str, Any]:
        return {"model": self.model, "parameter": self.parameter,
                "parameter2": self.parameter2, "fixed": self.fixed, "values": self.values,
                "values2": self.values2, "units": self.units,
                "regimes": [r.as_dict() for r in self.regimes],
                "grid": self.grid.tolist(), "stable": self.stable.tolist(),
                "transitions_per_period": [[None if not np.isfinite(v) else float(v)
                                            for v in row] for row in self.transitions]}


def label_of(point: SweepPoint, mode_names: Sequence[str]) -> tuple[tuple, str, int | None]:
    """The class key of a sweep point and its label: the modes entered per period."""
    if point.method == "error":
        return (FAILED,), FAILED, None
    if not point.converged:
        return (NOT_PERIODIC,), NOT_PERIODIC, None
    n = point.periods or 1
    seq = canonical(tuple(point.sequence))
    entries = point.entries_per_period
    parts = [f"{entries[m]:g} {m}" for m in mode_names if entries.get(m, 0) > 0]
    label = " + ".join(parts) + " per period" if parts else f"{point.mode0} only"
    if n > 1:
        label = f"period-{n}: {label}"
    return (n, seq), label, n


@explores
def regimes(model: ModelLike, parameter: str, values: Sequence[float], parameter2: str,
            values2: Sequence[float], *, params: Mapping[str, float | str] | None = None,
            workers: int = 1, executor: cf.Executor | None = None, n_max: int = N_MAX,
            tol: float = TOL, starts: int = OTHER_STARTS,
            progress: Callable[[int, int], None] | None = None) -> RegimeMap:
    """The regime map of ``parameter`` (columns) against ``parameter2`` (rows).

    Parameters
    ----------
    model : model from ``pwsys.load``
    parameter, values :
        The first parameter and its values (each row is a sweep over them).
    parameter2, values2 :
        The second parameter and its values (one row each).
    params : mapping, optional
        Other parameter overrides.
    workers, executor :
        As for :func:`~pwsys.analysis.sweep.sweep` (processes or a Dask executor).
    starts : int
        Other starts tried where the motion does not settle (see
        :func:`~pwsys.analysis.sweep.sweep`).
    progress : callable, optional
        ``progress(done, total)`` over all points.

    Returns
    -------
    RegimeMap
        ``grid[i, j]`` is the class id of ``(values[j], values2[i])``.
    """
    fixed = dict(params or {})
    if parameter2 == parameter or parameter2 in fixed:
        raise ParameterError("the two parameters must differ and not be fixed with -p")
    names = tuple(getattr(model, "parameter_names", ()))
    if parameter2 not in names:
        raise ParameterError(f"unknown parameter '{parameter2}' (parameters: "
                             f"{', '.join(names)})")
    vals = [float(v) for v in values]
    rows = [float(q) for q in values2]
    if not vals or not rows:
        raise ParameterError("a regime map needs values of both parameters")
    classes: dict[tuple, Regime] = {}
    grid = np.zeros((len(rows), len(vals)), dtype=int)
    stable = np.zeros_like(grid, dtype=bool)
    trans = np.full(grid.shape, np.nan)
    total = len(rows) * len(vals)
    done = [0] * len(rows)
    lock = threading.Lock()

    def row(i: int, pool: cf.Executor | None, processes: int) -> SweepResult:
        def tick(d: int, _total: int) -> None:
            with lock:
                done[i] = d
                progress(sum(done), total)

        return sweep(model, parameter, vals, params={**fixed, parameter2: rows[i]},
                     workers=processes, executor=pool, n_max=n_max, tol=tol, starts=starts,
                     progress=None if progress is None else tick)

    def shared(i: int, pool: cf.Executor) -> SweepResult | None:
        try:
            return row(i, pool, workers)
        except cf.process.BrokenProcessPool:
            return None  # (done again below)

    results: list[SweepResult | None]
    if executor is None and workers <= 1:
        results = [row(i, None, 1) for i in range(len(rows))]
    else:
        # One set of workers for the whole map, fed by the rows side by side (threads that
        # only wait on it): a row's few chunks alone would leave workers idle, and pools
        # started row after row cost more than the points.
        own = worker_pool(workers) if executor is None else None
        feed = cf.ThreadPoolExecutor(max_workers=min(len(rows), ROWS_AT_ONCE))
        try:
            results = list(feed.map(lambda i: shared(i, own or executor), range(len(rows))))
        except BaseException:  # (an interrupt: stop the rows without waiting for them)
            feed.shutdown(wait=False, cancel_futures=True)
            if own is not None:
                own.shutdown(wait=False, cancel_futures=True)
            raise
        feed.shutdown(wait=True)
        if own is not None:
            own.shutdown(wait=True)
            # A worker that died broke the shared pool: its rows again, each with a pool of
            # its own (where a chunk that kills its process twice is "not computed").
            for i, res in enumerate(results):
                if res is None or any(p.method == NOT_COMPUTED for p in res.points):
                    results[i] = row(i, None, workers)
        elif any(res is None for res in results):
            raise cf.process.BrokenProcessPool("the executor's workers were lost")
    name = results[-1].model
    points = [res.points for res in results]
    mode_names = model.mode_names  # after the sweeps (a composed model grows in them)
    for i, line in enumerate(points):
        for j, p in enumerate(line):
            key, label, n = label_of(p, mode_names)
            reg = classes.get(key)
            if reg is None:
                seq = list(key[1]) if len(key) == 2 else []
                taken = sum(r.label.split(" [")[0] == label for r in classes.values())
                if taken:  # the same modes entered in another order
                    label = f"{label} [{taken + 1}]"
                reg = classes[key] = Regime(id=len(classes), label=label, periods=n,
                                            sequence=seq)
            grid[i, j] = reg.id
            stable[i, j] = bool(p.stable)
            trans[i, j] = p.transitions_per_period
    units = dict(model.numeric(fixed).structure.units) if hasattr(model, "numeric") else {}
    return RegimeMap(model=name, parameter=parameter, parameter2=parameter2, fixed=fixed,
                     values=vals, values2=rows, regimes=list(classes.values()), grid=grid,
                     stable=stable, transitions=trans, units=units)


__all__ = ["Regime", "RegimeMap", "label_of", "regimes"]
