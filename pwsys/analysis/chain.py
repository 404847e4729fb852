"""A sweep chunk's consecutive plain points in one compiled call.

Most points of a sweep are *plain*: Newton on the period-1 map converges from
the predicted start (:func:`next_start`; without an orbit before, the initial
state after the warm-up periods), and the orbit is stable, isolated (no Floquet
multiplier at +1) and within the motion's reach. :func:`plain_points` runs such
points one after another without leaving compiled code -- the same Newton
(:func:`~.shooting.exact_newton`), multipliers, statistics and predictor the
Python search uses, on the same arrays -- and stops at the first point that is
not plain (another period, no convergence, unstable, a multiplier at +1, a map
the kernel does not complete in one call, an unusable parameter set), which the
Python search (:func:`~.steady.find_orbit`) then takes from the same start. A
point's result is the same either way: the compiled run only skips Python's
per-point work.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit

from ..core import kernel
from ..core.engine import buffers, run_state, zeno_windows
from ..core.kernel.flow import pack_set
from ..core.kernel.run import COMPLETED, MODE, run
from ..core.numeric import NumericModel
from ..core.options import (
    MAX_NEWTON,
    NEWTON_CAPACITY,
    STEP_BUDGET,
    WARMUP_PERIODS,
    SimOptions,
)
from .orbit import PeriodicOrbit, entries, rule_names
from .shooting import (
    CONVERGED,
    exact_newton,
    floquet_multipliers,
    moving_states,
    not_isolated,
    stable_multipliers,
)
from .stats import OutputStats, mode_shares, orbit_stats, signal_stats, signal_terms


@njit(cache=True)
def next_start(x1, m1, p1, r1, ok1, x2, m2, p2, r2, ok2, v, v1, v2, out):
    """Newton's start at the value ``v`` from the orbits at ``v1`` (start ``x1``, mode
    ``m1``, period ``p1``, transition rules ``r1``; ``ok1`` False: none) and ``v2``
    (``x2``...), into ``out``; returns its mode, or -1 without an orbit at ``v1``.

    After two orbits of the same structure (start mode, period, and the same
    transitions in the same order, at least one), their secant extrapolation in
    the value; else the last orbit's start as it is. An orbit without transitions
    is not extrapolated: a state its mode holds (a locked damper's position) is
    not unique, and moving it would move the sweep onto another orbit.
    """
    if not ok1:
        return -1
    for i in range(x1.shape[0]):
        out[i] = x1[i]
    if not ok2 or r1.shape[0] == 0 or m1 != m2 or p1 != p2 or r1.shape[0] != r2.shape[0]:
        return m1
    for k in range(r1.shape[0]):
        if r1[k] != r2[k]:
            return m1
    dv = v1 - v2
    if dv == 0.0:
        return m1
    r = (v - v1) / dv
    for i in range(x1.shape[0]):
        out[i] = x1[i] + r * (x1[i] - x2[i])
    return m1


@njit(cache=True)
def plain_points(sets, shared, sig, moving, cyclic, acyclic, t0, periods, zeno_windows,
                 usable, values, first, seeds, x0s, initial_mode, warmup, tol, max_newton,
                 max_events, max_iterations, zeno_events, step_budget, rs, rec, counts, out):
    """The points ``first, first + 1, ...`` of a chunk while they are plain; returns the
    first point that is not (to be searched from Python), or the chunk's length.

    ``sets`` and ``shared`` are the chunk's arrays (:func:`~pwsys.core.kernel.set_arrays`):
    point ``k``'s kernel tuple is made from them (:func:`~pwsys.core.kernel.flow.pack_set`,
    as :func:`~pwsys.core.kernel.pack_of` makes it). ``sig`` are the signals' terms of every set
    (:func:`~.stats.signal_terms`). ``seeds`` = ``(x, mode, periods, rules, count, ok)``,
    row 0 the orbit before the point, row 1 the one before that, is advanced in place;
    without an orbit before, the search starts from the set's initial state ``x0s[k]``
    after ``warmup`` periods, as :func:`~.steady.steady_state` does.
    ``out`` = ``(x0, mode0, iterations, residual, multipliers, n_multipliers, stats,
    fractions, rules, n_rules)``, a row per point.
    """
    kind, ptr, ta, tb, tc, nodes, ready = sig
    sx, smode, speriods, srules, scount, sok = seeds
    o_x, o_mode, o_it, o_res, o_mult, o_nmult, o_stats, o_frac, o_rules, o_nrules = out
    nm = sets[0].shape[1]
    nn = sx.shape[1]
    x = np.empty(nn)
    nxt = np.empty(nn)
    act = np.zeros(nn, dtype=np.bool_)
    history = np.empty(max_newton + 1)
    info = np.zeros(4)
    yes = nn >= 0  # a bool value, not the literal True (see exact_newton)
    k = first
    while k < values.shape[0]:
        if not usable[k] or not np.isfinite(periods[k]):
            return k
        c1, c2 = scount[0], scount[1]
        mode = next_start(sx[0], smode[0], speriods[0], srules[0, :c1], sok[0], sx[1],
                          smode[1], speriods[1], srules[1, :c2], sok[1], values[k],
                          values[k - 1], values[k - 2] if k >= 2 else np.nan, x)
        pm = pack_set(sets, shared, k)
        if mode < 0:
            # No orbit before: the model's initial state after the warm-up periods.
            status = run(pm, rs, yes, t0, x0s[k], initial_mode, t0 + warmup * periods[k],
                         not yes, max_events, max_iterations, zeno_events, zeno_windows[k],
                         step_budget, rec, counts)
            if status != COMPLETED:
                return k
            mode = rs[4][MODE]
            for i in range(nn):
                x[i] = rs[0][i]
        elif speriods[0] != 1:
            return k
        reach = _size(x, acyclic)
        info[0], info[1], info[2], info[3] = 1.0, np.inf, mode, 0.0
        verdict = exact_newton(pm, rs, moving[k], cyclic, t0, periods[k], x, mode, tol,
                               max_newton, max_events, max_iterations, zeno_events,
                               zeno_windows[k], step_budget, rec, counts, nxt, history, act,
                               info)
        if verdict != CONVERGED:
            return k
        mode = int(info[2])  # (the orbit's phase may lie in another mode: a restart)
        mults = floquet_multipliers(np.ascontiguousarray(rs[1][:nn, :nn]), act)
        if not stable_multipliers(mults):
            return k  # the search follows the motion on to the attracting orbit
        at_one, beyond = not_isolated(mults, _size(x, acyclic), reach)
        if at_one or beyond:
            return k
        ns, nt = counts[0], counts[1]
        seg_t = np.ascontiguousarray(rec[0][:ns])
        seg_mode = np.ascontiguousarray(rec[1][:ns])
        seg_z = np.ascontiguousarray(rec[2][:ns])
        table = orbit_stats(pm, (kind, ptr[k], ta[k], tb[k], tc[k], nodes[k], ready[k]), t0,
                            t0 + periods[k], seg_t, seg_mode, seg_z, ns)
        shares = mode_shares(seg_t, seg_mode, t0, t0 + periods[k], nm)
        # (element by element: an array assignment compiles numba's shape-error messages)
        for r in range(4):
            for i in range(table.shape[1]):
                o_stats[k, r, i] = table[r, i]
        for m in range(nm):
            o_frac[k, m] = shares[m]
        for i in range(nn):
            o_x[k, i] = x[i]
        o_mode[k] = mode
        o_it[k] = int(info[0])
        o_res[k] = info[1]
        o_nmult[k] = mults.shape[0]
        for q in range(mults.shape[0]):
            o_mult[k, q] = mults[q]
        o_nrules[k] = nt
        for q in range(nt):
            o_rules[k, q] = rec[4][q]
        # This orbit seeds the next points.
        for i in range(nn):
            sx[1, i] = sx[0, i]
            sx[0, i] = x[i]
        smode[1], speriods[1], scount[1], sok[1] = smode[0], speriods[0], scount[0], sok[0]
        for q in range(c1):
            srules[1, q] = srules[0, q]
        smode[0], speriods[0], scount[0], sok[0] = mode, 1, nt, True
        for q in range(nt):
            srules[0, q] = rec[4][q]
        k += 1
    return k


@njit(cache=True)
def _size(x, act):
    s = 0.0
    for i in range(x.shape[0]):
        if act[i]:
            s += x[i] * x[i]
    return np.sqrt(s)


class Seed(NamedTuple):
    """What the predictor reads of an orbit: its start, mode, period and transitions."""

    x0: np.ndarray
    mode: int
    periods: int
    rules: np.ndarray

    @classmethod
    def of(cls, orbit: PeriodicOrbit, model: NumericModel) -> Seed:
        rules = orbit.record.tr_rule if orbit.record is not None else np.zeros(0, np.int64)
        return cls(orbit.x0, model.mode_index(orbit.mode0), int(orbit.periods or 1), rules)


class PlainOrbit(NamedTuple):
    """A plain point's orbit as its readers see a :class:`~.orbit.PeriodicOrbit` (what
    :meth:`~.sweep.SweepPoint.from_orbit` reads), without its run record."""

    x0: np.ndarray
    mode0: str
    t0: float
    period: float
    floquet_multipliers: np.ndarray
    iterations: int
    residual: float
    outputs: dict[str, OutputStats]
    mode_fraction: dict[str, float]
    sequence: tuple[str, ...]
    entries: dict[str, float]
    transitions_per_period: float
    converged: bool = True
    method: str = "shooting"
    periods: int = 1
    stable: bool = True
    message: str = ""
    other_start: bool = False

    def entries_per_period(self) -> dict[str, float]:
        return self.entries


class PlainRun:
    """The compiled run (:func:`plain_points`) of one chunk's points: its arrays.

    Parameters
    ----------
    model : NumericModel
        The chunk's parameter sets, one per value (linear modes, no general signals).
    values : sequence of float
        The swept values.
    usable : sequence of bool
        Whether each set can be run at all (else its point is left to Python).
    """

    def __init__(self, model: NumericModel, options: SimOptions, values: Sequence[float],
                 usable: Sequence[bool], tol: float):
        st = model.structure
        c = np.ascontiguousarray
        self.model = model
        self.sets, self.shared = kernel.set_arrays(model, options.h_max)
        self.sig = (st.signal_kind, *signal_terms(model))
        self.moving = moving_states(model, None)
        self.periods = c(model.forcing_periods(), dtype=float)
        self.zeno = zeno_windows(model, options)
        self.options = options
        self.values = np.asarray(values, dtype=float)
        self.usable = np.asarray(usable, dtype=np.bool_)
        self.x0s = c(model.x0)
        self.tol = float(tol)
        P, n, cap = len(model), st.n, NEWTON_CAPACITY
        self.seeds = (np.zeros((2, n)), np.zeros(2, np.int64), np.zeros(2, np.int64),
                      np.zeros((2, cap), np.int64), np.zeros(2, np.int64),
                      np.zeros(2, np.bool_))
        self.out = (np.zeros((P, n)), np.zeros(P, np.int64), np.zeros(P, np.int64),
                    np.zeros(P), np.zeros((P, n), np.complex128), np.zeros(P, np.int64),
                    np.zeros((P, 4, len(st.signal_names))), np.zeros((P, st.n_modes)),
                    np.zeros((P, cap), np.int64), np.zeros(P, np.int64))
        self.state = run_state(model, options)
        self.rec = buffers(cap, st.N)
        self.counts = np.zeros(2, dtype=np.int64)

    def run(self, first: int, last: Seed | None, before: Seed | None) -> int:
        """Points ``first, ...`` while they are plain, from the orbits before ``first``;
        returns the first point left to the Python search (the chunk's length: none)."""
        cap = NEWTON_CAPACITY
        if (last is not None and (last.periods != 1 or len(last.rules) > cap)) \
                or (before is not None and len(before.rules) > cap):
            return first
        sx, smode, speriods, srules, scount, sok = self.seeds
        for row, seed in enumerate((last, before)):
            sok[row] = seed is not None
            if seed is not None:
                sx[row] = seed.x0
                smode[row], speriods[row], scount[row] = seed.mode, seed.periods, len(seed.rules)
                srules[row, :len(seed.rules)] = seed.rules
        opts = self.options
        st = self.model.structure
        return plain_points(self.sets, self.shared, self.sig, self.moving, st.cyclic,
                            st.acyclic, float(st.t0), self.periods, self.zeno, self.usable,
                            self.values, int(first), self.seeds, self.x0s, st.initial_mode,
                            WARMUP_PERIODS, self.tol, MAX_NEWTON,
                            opts.max_events, opts.max_iterations, opts.zeno_events,
                            STEP_BUDGET, self.state, self.rec, self.counts, self.out)

    def orbits(self, first: int, stop: int) -> list[tuple[PlainOrbit, Seed]]:
        """The orbits of points ``first`` to ``stop - 1`` (which :meth:`run` passed) and
        their seeds."""
        o_x, o_mode, o_it, o_res, o_mult, o_nmult, o_stats, o_frac, o_rules, o_nrules = \
            self.out
        model, st = self.model, self.model.structure
        names = st.mode_names
        part = slice(first, stop)
        rows = zip(range(first, stop), o_mode[part].tolist(), o_it[part].tolist(),
                   o_res[part].tolist(), o_nmult[part].tolist(), o_stats[part].tolist(),
                   o_frac[part].tolist(), o_nrules[part].tolist(),
                   self.periods[part].tolist(), strict=True)
        out = []
        for k, mode, it, res, n_mult, table, frac, n_rules, T in rows:
            # (views of the rows: a point's row is written once, by the run that passed it)
            rules = o_rules[k, :n_rules]
            x0 = o_x[k]
            fractions = dict(zip(names, frac, strict=True))
            orbit = PlainOrbit(
                x0, names[mode], st.t0, 1 * T, o_mult[k, :n_mult], it, res,
                signal_stats(model, table, k), fractions, rule_names(st, rules),
                entries(st, rules, fractions, 1), n_rules / 1)
            out.append((orbit, Seed(x0, mode, 1, rules)))
        return out


__all__ = ["PlainOrbit", "PlainRun", "Seed", "next_start", "plain_points"]
