"""Periodic steady state of a non-linear (smoothed) model: shooting with a
finite-difference Jacobian of the period map, plain integration as fallback.

The exact saltation machinery of ``periodic.py`` needs linear modes; here the
period map is a ``solve_ivp`` run, its Jacobian comes from forward
differences, and the orbit metrics from a dense sampling of one more run.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.integrate import simpson

from ..core.model import HybridModel
from ..core.smooth import integrate
from .metrics import OutputStats
from .periodic import PeriodicOrbit, forcing_period

SAMPLES = 4000  # per forcing period, for the metrics


def smooth_steady_state(model: HybridModel, *, n_max: int = 8, tol: float = 1e-10,
                        guess: PeriodicOrbit | tuple[np.ndarray, Any] | None = None,
                        warmup_periods: int = 2, max_periods: int = 400, max_newton: int = 12,
                        method: str | None = None) -> PeriodicOrbit:
    """Steady state of a model whose (single) mode is non-linear.

    The period map is integrated with ``rtol <= 1e-10``; the residual cannot go
    below that accuracy, so the periodicity tolerance is ``max(tol, 1e3 rtol)``.
    """
    T = forcing_period(model)
    t0, m = model.t0, model.initial_mode
    # The period map is integrated tighter than a plain run: Newton with a
    # finite-difference Jacobian needs a map that is smooth to well below tol.
    rtol = min(float(model.solver.get("rtol", 1e-8)), 1e-10)
    opts: dict[str, Any] = {"rtol": rtol, "atol": min(float(model.solver.get("atol", 1e-10)),
                                                       1e-12)}
    if method:
        opts["method"] = method
    tol = max(tol, 1e3 * rtol)
    act = ~model.cyclic
    if hasattr(guess, "x0"):  # a PeriodicOrbit or an OrbitGuess
        x, warm = np.array(guess.x0, dtype=float), 0
    elif guess is not None:
        x, warm = np.asarray(guess[0], dtype=float).copy(), 0
    else:
        x, warm = model.initial_state.copy(), warmup_periods

    def pmap(x: np.ndarray, n: int) -> np.ndarray:
        sol = integrate(model, m, t0, t0 + n * T, x, **opts)
        if not sol.success:
            raise ArithmeticError(f"solve_ivp: {sol.message}")
        return sol.y[:, -1]

    def residual(x: np.ndarray, px: np.ndarray) -> float:
        return float(np.linalg.norm(px[act] - x[act]) / (1 + np.linalg.norm(x[act])))

    if warm:
        x = pmap(x, warm)
    integrated, iterations = warm, 0
    for n in range(1, n_max + 1):
        xn = x.copy()
        for _ in range(max_newton):
            iterations += 1
            px = pmap(xn, n)
            res = residual(xn, px)
            if res <= tol:
                # A period-n solution may be a shorter orbit: report the least period.
                for d in range(1, n):
                    if n % d == 0 and residual(xn, pmap(xn, d)) <= tol:
                        n = d
                        px = pmap(xn, n)
                        break
                return _orbit(model, xn, n, T, "shooting", res, iterations, integrated,
                              _fd_jacobian(pmap, xn, n, act, px), opts)
            J = _fd_jacobian(pmap, xn, n, act, px)
            step = np.linalg.lstsq(J - np.eye(int(act.sum())), -(px[act] - xn[act]),
                                   rcond=None)[0]
            if not np.all(np.isfinite(step)):
                break
            xn[act] += step
            xn[~act] = px[~act]
    # Plain integration, period by period.
    strobe = [x.copy()]
    while integrated < max_periods:
        x = pmap(x, 1)
        integrated += 1
        strobe.append(x.copy())
        for n in range(1, min(n_max, len(strobe) - 1) + 1):
            res = residual(strobe[-1 - n], x)
            if res <= tol:
                return _orbit(model, x, n, T, "integration", res, iterations, integrated,
                              None, opts)
    orbit = _orbit(model, x, None, T, "none", float("nan"), iterations, integrated, None, opts)
    orbit.message = (f"no periodic orbit with period up to {n_max} forcing periods found "
                     f"within {max_periods} periods (statistics are of the last period)")
    return orbit


def _fd_jacobian(pmap: Any, x: np.ndarray, n: int, act: np.ndarray, px: np.ndarray
                 ) -> np.ndarray:
    idx = np.flatnonzero(act)
    J = np.zeros((len(idx), len(idx)))
    for k, j in enumerate(idx):
        e = 1e-6 * max(1.0, abs(x[j]))
        xp = x.copy()
        xp[j] += e
        J[:, k] = (pmap(xp, n)[act] - px[act]) / e
    return J


def _orbit(model: HybridModel, x: np.ndarray, n: int | None, T: float, method: str,
           res: float, iterations: int, integrated: int, J: np.ndarray | None,
           opts: dict[str, Any]) -> PeriodicOrbit:
    periods = n or 1
    t0 = model.t0
    t = t0 + np.linspace(0.0, periods * T, SAMPLES * periods + 1)
    sol = integrate(model, model.initial_mode, t0, t[-1], x, t_eval=t, **opts)
    Z = np.hstack([sol.y.T, model.generator.states(sol.t)])
    Y = np.hstack([sol.y.T, model.modes[model.initial_mode].outputs(Z)])
    names = list(model.state_names) + list(model.output_names)
    span = periods * T
    stats = {}
    for i, name in enumerate(names):
        y = Y[:, i]
        stats[name] = OutputStats(float(y.max()), float(y.min()),
                                  float(simpson(y, x=sol.t) / span),
                                  float(np.sqrt(max(simpson(y**2, x=sol.t) / span, 0.0))))
    mults = np.zeros(0, dtype=complex)
    stable = None
    if J is not None:
        mults = np.linalg.eigvals(J)
        mults = mults[np.argsort(-np.abs(mults))]
        stable = bool(np.all(np.abs(mults) < 1.0))
    act = ~model.cyclic
    return PeriodicOrbit(
        model=model.name, parameters=dict(model.parameters), converged=method != "none",
        method=method, forcing_period=T, periods=n, t0=t0, x0=x.copy(),
        mode0=model.mode_names[model.initial_mode], floquet_multipliers=mults, stable=stable,
        residual=res, iterations=iterations, periods_integrated=integrated, transitions=[],
        outputs=stats, mode_fraction={model.mode_names[model.initial_mode]: 1.0},
        active_states=tuple(np.array(model.state_names)[act]), state_names=model.state_names)
