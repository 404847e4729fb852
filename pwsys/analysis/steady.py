"""Periodic steady state of a harmonically forced model, by shooting.

The period map ``x(t0) -> x(t0 + n T)`` is evaluated by the engine with its
Jacobian (:mod:`.shooting`); Newton on ``P(x) - x = 0`` finds the orbit in a
few map evaluations instead of the hundreds of periods a lightly damped system
needs to settle. When Newton does not converge the orbit is sought by plain
integration, period by period, with period-n detection up to ``n_max`` and
Newton retried on candidates.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..core.numeric import ModelLike, NumericModel, numeric_model
from ..core.options import MAX_NEWTON, MAX_PERIODS, N_MAX, TOL, WARMUP_PERIODS, SimOptions
from ..core.smooth import integrate
from ..errors import SimulationError
from .orbit import OrbitGuess, PeriodicOrbit
from .shooting import (
    KernelMap,
    PeriodImage,
    PeriodMap,
    SmoothMap,
    floquet,
    newton,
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
    if isinstance(like, KernelMap) and (options is None or like.runner.options is options):
        like.use(model, t0, T)
        return like
    return KernelMap(model, t0, T, options)


def steady_state(model: ModelLike, *, params: Mapping[str, float | str] | None = None,
                 n_max: int = N_MAX, tol: float = TOL, guess: Guess = None,
                 warmup_periods: int = WARMUP_PERIODS, max_periods: int = MAX_PERIODS,
                 max_newton: int = MAX_NEWTON, options: SimOptions | None = None,
                 method: str | None = None) -> PeriodicOrbit:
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
        Bounds of every period map.
    method : str, optional
        ``solve_ivp`` method of a smoothed model.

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
    nm = numeric_model(model, params)
    if method:
        nm = nm.with_solver(method=method)
    return find_orbit(period_map(nm, options), nm, n_max=n_max, tol=tol, guess=guess,
                      warmup_periods=warmup_periods, max_periods=max_periods,
                      max_newton=max_newton)


def find_orbit(pmap: PeriodMap, nm: NumericModel, *, n_max: int = N_MAX, tol: float = TOL,
               guess: Guess = None, warmup_periods: int = WARMUP_PERIODS,
               max_periods: int = MAX_PERIODS, max_newton: int = MAX_NEWTON) -> PeriodicOrbit:
    """The search of :func:`steady_state` on a period map of ``nm`` (one parameter set)."""
    if isinstance(pmap, SmoothMap):
        tol = max(tol, pmap.tol_floor)
    st = nm.structure
    x, m, warm = _start(nm, guess, warmup_periods)
    integrated = 0
    if warm:
        img = _map(pmap, x, m, warm, False)
        x, m = img.x.copy(), img.mode
        integrated += warm
    res = newton(pmap, x, m, 1, tol, max_newton, st.cyclic)
    iterations = res.iterations
    if res.converged:
        return _orbit(nm, pmap, res.x, res.mode, 1, res.image, "shooting", iterations,
                      integrated, res.residual, tol)
    # Plain integration with period-n detection; Newton is retried on candidates.
    strobe = [(x.copy(), m)]
    tried: set[tuple[int, int]] = set()
    act = ~st.cyclic
    while integrated < max_periods:
        img = _map(pmap, x, m, 1, False)
        x, m = img.x.copy(), img.mode
        integrated += 1
        strobe.append((x.copy(), m))
        for n in range(1, n_max + 1):
            if len(strobe) <= n:
                break
            xp, mp = strobe[-1 - n]
            if mp != m:
                continue
            gap = float(np.linalg.norm(x[act] - xp[act]) / (1 + np.linalg.norm(x[act])))
            if gap <= tol:
                final = _map(pmap, x, m, n, True)
                return _orbit(nm, pmap, x, m, n, final, "integration", iterations, integrated,
                              residual(x, final), tol)
            bucket = (n, int(np.floor(np.log10(max(gap, 1e-300)))))
            if gap <= 1e-4 and bucket not in tried:
                tried.add(bucket)
                again = newton(pmap, x, m, n, tol, max_newton, st.cyclic)
                iterations += again.iterations
                if again.converged:
                    return _orbit(nm, pmap, again.x, again.mode, n, again.image, "shooting",
                                  iterations, integrated, again.residual, tol)
    last = _map(pmap, x, m, 1, False)
    orbit = _orbit(nm, pmap, x, m, None, last, "none", iterations, integrated, float("nan"),
                   tol)
    orbit.message = (f"no periodic orbit with period up to {n_max} forcing periods found "
                     f"within {max_periods} periods (statistics are of the last period)")
    return orbit


def _start(model: NumericModel, guess: Guess, warmup: int) -> tuple[np.ndarray, int, int]:
    """The search's start ``(x, mode, warm-up periods)``."""
    st = model.structure
    if isinstance(guess, PeriodicOrbit | OrbitGuess):
        return np.array(guess.x0, dtype=float), st.mode_index(guess.mode0), 0
    if guess is not None:
        x = np.asarray(guess[0], dtype=float).copy()
        if x.shape != (st.n,):
            raise ValueError(f"a guess needs {st.n} states ({', '.join(st.state_names)})")
        return x, st.mode_index(guess[1]), 0
    return model.x0[0].copy(), st.initial_mode, int(warmup)


def _map(pmap: PeriodMap, x: np.ndarray, m: int, n: int, sensitivity: bool) -> PeriodImage:
    img = pmap(x, m, n, sensitivity)
    if not img.ok:
        raise SimulationError(img.message)
    return img


def _orbit(model: NumericModel, pmap: PeriodMap, x: np.ndarray, m: int, n: int | None,
           image: PeriodImage, method: str, iterations: int, integrated: int, res: float,
           tol: float) -> PeriodicOrbit:
    """The one builder of a :class:`PeriodicOrbit`: least period, statistics, stability."""
    if n is not None and n > 1:
        # A period-n solution may be a shorter orbit: report the least period.
        for d in range(1, n):
            if n % d:
                continue
            short = _map(pmap, x, m, d, True)
            if short.mode == m and residual(x, short) <= tol:
                n, image = d, short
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
    mults, stable = floquet(image.jacobian, image.active) if converged else (
        np.zeros(0, dtype=complex), None)
    return PeriodicOrbit(
        model=st.name, parameters=model.parameter_values(), converged=converged,
        method=method, forcing_period=pmap.T, periods=n, t0=t0, x0=np.array(x, dtype=float),
        mode0=st.mode_names[m], floquet_multipliers=mults, stable=stable, residual=res,
        iterations=iterations, periods_integrated=integrated, outputs=stats,
        mode_fraction=fractions,
        active_states=tuple(np.array(st.state_names)[image.active].tolist()),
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
