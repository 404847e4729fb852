"""Periodic steady state of a harmonically forced model, by shooting.

The period map ``x(t0) -> x(t0 + n T)`` is evaluated by the engine with its
Jacobian (:mod:`.shooting`); Newton on ``P(x) - x = 0`` finds the orbit in a
few map evaluations instead of the hundreds of periods a lightly damped system
needs to settle. When Newton does not converge the orbit is sought by plain
integration, period by period, with period-n detection up to ``n_max`` and
Newton retried on candidates.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping

import numpy as np

from ..core.numeric import ModelLike, NumericModel, explores, numeric_model
from ..core.options import (
    FAR_BEYOND,
    MAX_NEWTON,
    MAX_PERIODS,
    N_MAX,
    NEWTON_GAP,
    OTHER_STARTS,
    SHORTER,
    START_SPREAD,
    STEADY_MAX_WALL,
    TOL,
    TOL_FLOOR,
    WARMUP_PERIODS,
    SimOptions,
)
from ..core.smooth import integrate
from ..errors import ParameterError, SimulationError
from .orbit import OrbitGuess, PeriodicOrbit
from .shooting import (
    KernelMap,
    PeriodImage,
    PeriodMap,
    SmoothMap,
    newton,
    not_isolated,
    residual,
)
from .stats import SAMPLES, OutputStats, mode_fractions, sampled_stats, segment_stats

Guess = PeriodicOrbit | OrbitGuess | tuple[np.ndarray, str | int] | None


def period_map(model: NumericModel, options: SimOptions | None = None,
               like: PeriodMap | None = None) -> PeriodMap:
    """The period map of one parameter set: exact, or ``solve_ivp`` for a smoothed model.

    ``like``, an exact map of another set of the same model with the same options, is
    re-pointed at this set and returned (its work buffers serve a whole sweep chunk).
    """
    T = model.forcing_period()
    t0 = model.structure.t0
    if model.smooth:
        return SmoothMap(model, t0, T)
    if isinstance(like, KernelMap) and (options is None or like.options is options):
        like.use(model, t0, T)
        return like
    return KernelMap(model, t0, T, options)


@explores
def steady_state(model: ModelLike, *, params: Mapping[str, float | str] | None = None,
                 n_max: int = N_MAX, tol: float = TOL, guess: Guess = None,
                 warmup_periods: int = WARMUP_PERIODS, max_periods: int = MAX_PERIODS,
                 max_newton: int = MAX_NEWTON, options: SimOptions | None = None,
                 method: str | None = None, attracting: bool = True,
                 starts: int = OTHER_STARTS,
                 max_wall: float | None = STEADY_MAX_WALL) -> PeriodicOrbit:
    """Periodic steady state of a harmonically forced model.

    Parameters
    ----------
    model : model from ``pwsys.load`` or NumericModel
        The model; with ``params``, its parameter overrides.
    n_max : int
        Largest ``n`` of a period-n orbit searched for.
    tol : float
        Relative residual ``|P^n(x) - x| / (1 + |x|)`` accepted as periodic (for a
        smoothed model at least ``1e3`` times its integration tolerance).
    guess : PeriodicOrbit, OrbitGuess or (x0, mode), optional
        Start (continuation in a sweep); default: the model's initial state
        after ``warmup_periods`` forcing periods.
    max_periods : int
        Bound on plain integration when Newton does not converge.
    max_newton : int
        Bound on Newton iterations per attempt.
    options : SimOptions, optional
        Bounds of every period map (default: at most ``MAX_EVENTS`` transitions each).
    max_wall : float or None
        Wall-clock bound of the whole search in seconds (default 300; None: none).
    method : str, optional
        ``solve_ivp`` method of a smoothed model.
    attracting : bool
        Report the attracting orbit the motion reaches (default): an unstable orbit
        Newton lands on is passed over and the motion followed on from the start. With
        False, the first orbit found is reported whatever its stability.
    starts : int
        When the motion from the start reaches no attracting orbit (it does not settle
        within ``max_periods``), Newton is tried from this many other starts for every
        period up to ``n_max`` (0: not). A stable orbit found so is reported with
        ``other_start`` True and a message: it coexists with the motion from the start.
        (Not for smoothed models.)

    Returns
    -------
    PeriodicOrbit
        ``converged`` is False (with ``message``) when no orbit is found.

    Raises
    ------
    SimulationError
        If the model has no (commensurate) harmonic input, or a period map stops
        (event loop, Zeno behaviour, diverging flow).
    """
    check_search(n_max, tol, max_wall, starts=starts)
    nm = numeric_model(model, params)
    if method:
        nm = nm.with_solver(method=method)
    return find_orbit(period_map(nm, options), nm, n_max=n_max, tol=tol, guess=guess,
                      warmup_periods=warmup_periods, max_periods=max_periods,
                      max_newton=max_newton, attracting=attracting, starts=starts,
                      max_wall=max_wall)


def check_search(n_max: int, tol: float, max_wall: float | None = None,
                 max_events: int = 1, starts: int = 0) -> None:
    """Refuse search settings that cannot work: ``n_max < 1``, a tolerance that is not a
    positive number at least :data:`~pwsys.core.options.TOL_FLOOR` (a period map is exact
    only to rounding, ~1e-15 of the state: below that, the least period cannot be told
    and a period-1 orbit would be reported as a longer one), a wall-clock bound that is
    not positive, an event bound below 1, a negative number of other starts."""
    if not (isinstance(n_max, int | np.integer) and n_max >= 1):
        raise ParameterError(f"n_max must be a positive integer, not {n_max!r}")
    if not (isinstance(tol, float | int | np.floating) and np.isfinite(tol) and tol > 0):
        raise ParameterError(f"tol must be a positive number, not {tol!r}")
    if tol < TOL_FLOOR:
        raise ParameterError(f"tol={tol:g} is below what rounding allows: a period map is "
                             f"exact to ~1e-15 of the state; use tol >= {TOL_FLOOR:g}")
    if max_wall is not None and not max_wall > 0:
        raise ParameterError(f"max_wall must be positive (or None), not {max_wall!r}")
    if not (isinstance(max_events, int) and max_events >= 1):
        raise ParameterError(f"max_events must be a positive integer, not {max_events!r}")
    if not (isinstance(starts, int | np.integer) and starts >= 0):
        raise ParameterError(f"starts must be a non-negative integer, not {starts!r}")


def find_orbit(pmap: PeriodMap, nm: NumericModel, *, n_max: int = N_MAX, tol: float = TOL,
               guess: Guess = None, warmup_periods: int = WARMUP_PERIODS,
               max_periods: int = MAX_PERIODS, max_newton: int = MAX_NEWTON,
               attracting: bool = False, starts: int = 0,
               max_wall: float | None = None) -> PeriodicOrbit:
    """The search of :func:`steady_state` on a period map of ``nm`` (one parameter set).

    With ``attracting``, an unstable orbit is not the answer: the search goes on by
    plain integration from its start (the motion a slow experiment follows) to the
    attracting orbit, and says so if it reaches none; then, with ``starts``, Newton from
    other starts looks for a coexisting stable orbit. ``max_wall`` bounds the whole
    search (s): a period map running past it stops it with a SimulationError.
    """
    if max_wall is not None:
        pmap.bound((time.monotonic() + max_wall,
                    f"the steady-state search stopped at its wall-clock bound of "
                    f"{max_wall:g} s (max_wall; raise it to go on)"))
    try:
        return _search(pmap, nm, n_max, tol, guess, warmup_periods, max_periods, max_newton,
                       attracting, starts)
    finally:
        pmap.bound(None)


class _Search:
    """One steady-state search on a period map: its settings, its counters and the first
    unstable orbit it met (passed over when the attracting orbit is wanted)."""

    def __init__(self, pmap: PeriodMap, nm: NumericModel, n_max: int, tol: float,
                 max_newton: int, attracting: bool):
        self.pmap, self.nm = pmap, nm
        self.n_max, self.tol, self.max_newton = n_max, tol, max_newton
        self.attracting = attracting
        self.cyclic = nm.structure.cyclic
        self.act = nm.structure.acyclic
        self.iterations = 0
        self.integrated = 0
        self.unstable: PeriodicOrbit | None = None
        self.reach = 0.0  # how far the motion from the start reaches
        self.start: tuple[np.ndarray, int]  # (set by the search before its first map)

    def size(self, x: np.ndarray) -> float:
        return size(x, self.act)

    def accepted(self, orbit: PeriodicOrbit) -> bool:
        if self.attracting and orbit.converged and orbit.stable is False:
            self.unstable = self.unstable or orbit
            return False
        return True

    def newton(self, x: np.ndarray, m: int, n: int) -> PeriodicOrbit | None:
        """Newton on the period-``n`` map from ``(x, m)``: the orbit, if it converges to
        one that is accepted."""
        res = newton(self.pmap, x, m, n, self.tol, self.max_newton, self.cyclic)
        self.iterations += res.iterations
        if not res.converged:
            return None
        orbit = _accept(self.nm, self.pmap, res.x, res.mode, n, res.image, "shooting",
                        self.iterations, self.integrated, res.residual, self.tol, self.reach,
                        self.start)
        return orbit if self.accepted(orbit) else None

    def settle(self, x: np.ndarray, m: int, max_periods: int, strobe: list
               ) -> PeriodicOrbit | None:
        """Plain integration from ``(x, m)`` with period-n detection, Newton retried on
        near returns, until ``max_periods`` periods have been integrated in all; the
        states at the period boundaries are appended to ``strobe``.

        Returns the orbit, or a failed one if the response grows without bound, or
        None."""
        start_size = self.size(x)
        tried: set[tuple[int, int]] = set()
        strobe.append((x.copy(), m))
        first = len(strobe) - 1
        while self.integrated < max_periods:
            img = _map(self.pmap, x, m, 1, False)
            x, m = img.x.copy(), img.mode
            self.integrated += 1
            size = self.size(x)
            if not size <= FAR_BEYOND**2 * (1.0 + start_size):  # (also NaN)
                return _no_orbit(self.nm, self.pmap, self.start, self.iterations,
                                 self.integrated, self.tol, (
                    f"the response grows without bound: |x| = {size:.3g} after "
                    f"{self.integrated} periods from |x| = {start_size:.3g} (no periodic "
                    "orbit; statistics are of one period from the start)"))
            self.reach = max(self.reach, size)
            strobe.append((x.copy(), m))
            for n in range(1, self.n_max + 1):
                if len(strobe) - first <= n:
                    break
                xp, mp = strobe[-1 - n]
                if mp != m:
                    continue
                gap = float(np.linalg.norm(x[self.act] - xp[self.act]) / (1 + size))
                if gap <= self.tol:
                    final = _map(self.pmap, x, m, n, True)
                    orbit = _accept(self.nm, self.pmap, x, m, n, final, "integration",
                                    self.iterations, self.integrated, residual(x, final),
                                    self.tol, self.reach, self.start)
                    if self.accepted(orbit):
                        return orbit
                bucket = (n, int(np.floor(np.log10(max(gap, 1e-300)))))
                if gap <= NEWTON_GAP and bucket not in tried:
                    tried.add(bucket)
                    orbit = self.newton(x, m, n)
                    if orbit is not None:
                        return orbit
        return None

    def other_starts(self, strobe: list, count: int) -> tuple[PeriodicOrbit, str] | None:
        """A stable orbit found by Newton from ``count`` other starts, for every period up
        to ``n_max`` (shortest first): the points of a Halton sequence in the box the
        motion visited (``strobe``), widened :data:`START_SPREAD` times about its centre,
        each in the mode of the nearest visited state. Newton's own basin is not the
        motion's: it reaches coexisting attractors whose basins are thin."""
        X = np.array([x for x, _ in strobe])
        modes = [m for _, m in strobe]
        act = np.flatnonzero(self.act)
        if not len(act):
            return None
        lo, hi = X[:, act].min(axis=0), X[:, act].max(axis=0)
        centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        half = np.maximum(half, 1e-3 * (1.0 + np.abs(centre)))
        unit = halton(count, len(act))
        starts = []
        for u in unit:
            x = X[-1].copy()
            x[act] = centre + START_SPREAD * half * (2.0 * u - 1.0)
            near = int(np.argmin(np.sum(((X[:, act] - x[act]) / half) ** 2, axis=1)))
            starts.append((x, modes[near]))
        for n in range(1, self.n_max + 1):
            for i, (x, m) in enumerate(starts):
                try:
                    orbit = self.newton(x, m, n)
                except SimulationError:
                    continue  # this start's map stops (e.g. leaves its mode): not a start
                if orbit is not None and orbit.converged and orbit.stable:
                    return orbit, f"start {i + 1} of {count}, Newton on the period-{n} map"
        return None


def halton(count: int, dim: int) -> np.ndarray:
    """Points 1 to ``count`` of the (unscrambled) Halton sequence in ``[0, 1)^dim``: the
    radical inverses of the point's index in the first ``dim`` primes (a deterministic,
    evenly spread set; point 0, the corner, is left out)."""
    primes: list[int] = []
    p = 2
    while len(primes) < dim:
        if all(p % q for q in primes):
            primes.append(p)
        p += 1
    out = np.zeros((count, dim))
    for k in range(count):
        for d, base in enumerate(primes):
            i, f = k + 1, 1.0
            while i:
                f /= base
                out[k, d] += f * (i % base)
                i //= base
    return out


def _search(pmap: PeriodMap, nm: NumericModel, n_max: int, tol: float, guess: Guess,
            warmup_periods: int, max_periods: int, max_newton: int, attracting: bool,
            starts: int) -> PeriodicOrbit:
    if isinstance(pmap, SmoothMap):
        tol = max(tol, pmap.tol_floor)
        starts = 0  # (a finite-difference Newton per start: too slow to search with)
    s = _Search(pmap, nm, n_max, tol, max_newton, attracting)
    x, m, warm, n0 = _start(nm, guess, warmup_periods)
    n0 = min(n0, n_max)
    if warm:
        img = _map(pmap, x, m, warm, False)
        x, m = img.x.copy(), img.mode
        s.integrated += warm
    s.start = (x.copy(), m)
    s.reach = s.size(x)
    # Newton at the guess's period first (a period-2 branch continues as period 2).
    orbit = s.newton(x, m, n0)
    if orbit is not None:
        return orbit
    strobe: list[tuple[np.ndarray, int]] = []
    orbit = s.settle(x, m, max_periods, strobe)
    if orbit is not None:
        return orbit
    x, m = strobe[-1]
    if attracting and starts:
        found = s.other_starts(strobe, starts)
        if found is not None:
            orbit, how = found
            orbit.other_start = True
            orbit.message = (
                f"the motion from the start does not settle into a periodic orbit within "
                f"{max_periods} periods; this stable period-{orbit.periods} orbit coexists "
                f"with it and was found from another start ({how})")
            return orbit
    last = _map(pmap, x, m, 1, False)
    orbit = build_orbit(nm, pmap, x, m, None, last, "none", s.iterations, s.integrated,
                        float("nan"), tol)
    tried = f" or from {starts} other starts" if attracting and starts else ""
    orbit.message = (f"no periodic orbit with period up to {n_max} forcing periods found "
                     f"from this start within {max_periods} periods{tried} (statistics are "
                     "of the last period)")
    if s.unstable is not None:
        mu = max(abs(v) for v in s.unstable.floquet_multipliers)
        orbit.message = (f"no attracting periodic orbit with period up to {n_max} forcing "
                         f"periods reached from this start within {max_periods} periods"
                         f"{tried}; an unstable period-{s.unstable.periods} orbit exists "
                         f"there (max |Floquet multiplier| {mu:.3g}), and other orbits may "
                         "coexist; statistics are of the last period")
    return orbit


def _accept(model: NumericModel, pmap: PeriodMap, x: np.ndarray, m: int, n: int,
            image: PeriodImage, method: str, iterations: int, integrated: int, res: float,
            tol: float, reach: float, start: tuple[np.ndarray, int]) -> PeriodicOrbit:
    """The orbit of a converged search, unless the fixed point is not an isolated orbit.

    A Floquet multiplier at +1 means the period map has no isolated fixed point near
    there (``P - I`` is singular): at a resonance without enough damping the response
    grows without bound and Newton's "fixed point" is rounding amplified by the
    singular matrix, far beyond anything the motion reaches; with a bounded fixed point
    it is a family of orbits. Neither is reported as an orbit or seeds a sweep's next
    point; the statistics are then of one period from the search's start.
    """
    orbit = build_orbit(model, pmap, x, m, n, image, method, iterations, integrated, res, tol)
    far = size(np.asarray(x), model.structure.acyclic)
    at_one, beyond = not_isolated(np.asarray(orbit.floquet_multipliers, dtype=complex), far,
                                  reach)
    if not (at_one or beyond):
        return orbit
    if beyond:
        why = "a Floquet multiplier at +1 and" if at_one else "Newton's"
        message = (
            f"resonance: the response grows without bound ({why} fixed point of the period "
            f"map at |x| = {far:.3g}, far beyond the |x| = {reach:.3g} the motion reaches: "
            "no isolated periodic orbit; statistics are of one period from the start)")
    else:
        message = (
            "no isolated periodic orbit: a Floquet multiplier at +1, so the orbits form a "
            "family (a free coordinate that should be marked `cyclic: true`, or the fold of "
            "a response curve); statistics are of one period from the start")
    return _no_orbit(model, pmap, start, iterations, integrated, tol, message)


def size(x: np.ndarray, act: np.ndarray) -> float:
    """``|x|`` on the states ``act`` (``numpy.linalg.norm``'s sum, without its overhead)."""
    v = x[act]
    return math.sqrt(v.dot(v))


def _no_orbit(model: NumericModel, pmap: PeriodMap, start: tuple[np.ndarray, int],
              iterations: int, integrated: int, tol: float, message: str) -> PeriodicOrbit:
    """No orbit, and why: the statistics of one period of the real motion from the
    search's start (not of a fixed point that is no orbit)."""
    last = _map(pmap, start[0], start[1], 1, False)
    failed = build_orbit(model, pmap, start[0], start[1], None, last, "none", iterations,
                    integrated, float("nan"), tol)
    failed.message = message
    return failed


def _start(model: NumericModel, guess: Guess, warmup: int
           ) -> tuple[np.ndarray, int, int, int]:
    """The search's start ``(x, mode, warm-up periods, period n of the guess)``."""
    st = model.structure
    if isinstance(guess, PeriodicOrbit | OrbitGuess):
        return (np.array(guess.x0, dtype=float), st.mode_index(guess.mode0), 0,
                int(guess.periods or 1))
    if guess is not None:
        x = np.asarray(guess[0], dtype=float).copy()
        if x.shape != (st.n,):
            raise ValueError(f"a guess needs {st.n} states ({', '.join(st.state_names)})")
        return x, st.mode_index(guess[1]), 0, 1
    return model.x0[0].copy(), st.initial_mode, int(warmup), 1


def _map(pmap: PeriodMap, x: np.ndarray, m: int, n: int, sensitivity: bool) -> PeriodImage:
    img = pmap(x, m, n, sensitivity)
    if not img.ok:
        raise SimulationError(img.message)
    return img


def build_orbit(model: NumericModel, pmap: PeriodMap, x: np.ndarray, m: int, n: int | None,
           image: PeriodImage, method: str, iterations: int, integrated: int, res: float,
           tol: float) -> PeriodicOrbit:
    """The one builder of a :class:`PeriodicOrbit`: least period, statistics, stability."""
    if n is not None and n > 1:
        # A period-n solution may be a shorter orbit: report the least period. A return
        # after d periods close to the start (the period-n search stopped at its own
        # residual) is polished by Newton on period d before it is taken.
        for d in range(1, n):
            if n % d:
                continue
            short = _map(pmap, x, m, d, True)
            gap = residual(x, short)
            if short.mode != m or gap > SHORTER * tol:
                continue
            if gap > tol:
                polished = newton(pmap, x, m, d, tol, MAX_NEWTON, model.structure.cyclic)
                if not polished.converged or polished.mode != m:
                    continue
                x, short = polished.x, polished.image
            n, image, res = d, short, residual(x, short)
            break
    st = model.structure
    span = (n or 1) * pmap.T
    t0 = pmap.t0
    rec = image.record
    if rec is not None:
        stats = segment_stats(model, rec.seg_t, rec.seg_mode, rec.seg_z, t0, t0 + span)
        fractions = mode_fractions(model, rec.seg_t, rec.seg_mode, t0, t0 + span)
    else:
        stats = _smooth_stats(model, x, m, t0, span, n or 1, pmap)
        fractions = {name: float(i == m) for i, name in enumerate(st.mode_names)}
    converged = method != "none"
    mults, stable = image.stability if converged else (
        np.zeros(0, dtype=complex), None)
    return PeriodicOrbit(
        model=st.name, parameters=model.parameter_values(), converged=converged,
        method=method, forcing_period=pmap.T, periods=n, t0=t0, x0=np.array(x, dtype=float),
        mode0=st.mode_names[m], floquet_multipliers=mults, stable=stable, residual=res,
        iterations=iterations, periods_integrated=integrated, outputs=stats,
        mode_fraction=fractions,
        active_states=tuple([name for name, a in zip(st.state_names, image.active.tolist(),
                                                     strict=True) if a]),
        state_names=st.state_names, record=rec, units=dict(st.units))


def _smooth_stats(model: NumericModel, x: np.ndarray, m: int, t0: float, span: float,
                  periods: int, pmap: PeriodMap) -> dict[str, OutputStats]:
    """Statistics of a smoothed orbit from a dense ``solve_ivp`` run."""
    t = t0 + np.linspace(0.0, span, SAMPLES * periods + 1)
    opts = getattr(pmap, "opts", {})
    sol = integrate(model, m, t0, t[-1], x, t_eval=t, **opts)
    Z = np.hstack([sol.y.T, model.generator(sol.t)])
    table = sampled_stats(sol.t, model.signals(m, Z))
    return {name: OutputStats(*map(float, table[:, i]))
            for i, name in enumerate(model.structure.signal_names)}
