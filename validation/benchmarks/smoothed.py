"""The smoothed model written by hand for ``solve_ivp``: ``Tf = Tsf tanh(sigma delta1_dot)``.

The usual way around the discontinuity (Duan & Singh 2006, eqs 14-16, and
``models/driveline_smooth.yaml``): one smooth right-hand side, no events, any
integrator. The equations are those of the slip modes of :mod:`.plain` with
the friction torque replaced by ``Tsf tanh(sigma delta1_dot)``:

* rhs ``y' = A y + b0 + bs sin(w t) + e Tf(y1)``, ``A, b0, bs`` built once;
* ``rtol 1e-8, atol 1e-10`` (the model file's solver settings);
* for LSODA the analytic Jacobian is passed (a careful user does, the problem
  is stiff near zero slip: ``d Tf / d delta1_dot = Tsf sigma`` over ``I2``
  gives an eigenvalue near ``-2e6 1/s`` for sigma = 100); RK45 takes none;
* period after period from rest until the period-start state repeats to
  ``1e-6`` relative, as in :mod:`.plain`; the maximum of delta2 is located by
  a ``delta2_dot`` falling event on the last period.

For sigma = 100 the model is stiff for an explicit method: RK45 is stability
limited to steps of about a microsecond, i.e. ~1e5 steps per forcing period.
:func:`period_cost` times single periods so that a full RK45 steady state
need not be run inside the benchmark's time budget.

Nothing here imports pwsys.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .plain import ACTIVE, ATOL, REPEAT_TOL, RTOL, SLIP_POS, Driveline, initial_state, mode_system


@dataclass
class SmoothResult:
    """Outcome of :func:`steady_state`."""

    converged: bool
    periods: int
    x0: np.ndarray  # state at the start of the last period
    d2_max: float  # over the last period
    nfev: int  # rhs calls, all periods


class SmoothDriveline:
    """Right-hand side and Jacobian of the tanh-smoothed driveline at one frequency."""

    def __init__(self, p: Driveline, sigma: float = 100.0) -> None:
        self.p, self.sigma, self.w = p, sigma, p.omega
        # Slip-mode matrices with Tf = 0; the friction torque enters through e (eqs 15-16).
        self.A, self.b0, self.bs = mode_system(Driveline(**{**p.__dict__, "Tsf": 0.0}),
                                               SLIP_POS)
        self.e = np.array([0.0, -(1 + p.I2 / p.I1), 0.0, 1.0]) / p.I2

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        tf = self.p.Tsf * np.tanh(self.sigma * y[1])
        return self.A @ y + self.b0 + self.bs * np.sin(self.w * t) + self.e * tf

    def jac(self, t: float, y: np.ndarray) -> np.ndarray:
        dtf = self.p.Tsf * self.sigma * (1.0 - np.tanh(self.sigma * y[1]) ** 2)
        J = self.A.copy()
        J[:, 1] += self.e * dtf
        return J


def _d2_peak(t: float, y: np.ndarray) -> float:
    return y[3]


_d2_peak.terminal, _d2_peak.direction = False, -1  # type: ignore[attr-defined]


def one_period(sd: SmoothDriveline, method: str, t0: float, y0: np.ndarray,
               peaks: bool = False) -> tuple[np.ndarray, float, int]:
    """One forcing period: end state, max of delta2 (``peaks`` only, else nan), rhs calls."""
    T = 1.0 / sd.p.f
    kw = {"jac": sd.jac} if method in ("LSODA", "Radau", "BDF") else {}
    sol = solve_ivp(sd.rhs, (t0, t0 + T), y0, method=method, rtol=RTOL, atol=ATOL,
                    events=[_d2_peak] if peaks else None, dense_output=False, **kw)
    if not sol.success:
        raise ArithmeticError(f"solve_ivp ({method}) at t={t0:g}: {sol.message}")
    d2max = float("nan")
    if peaks:
        d2max = float(max(sol.y[2].max(), *sol.y_events[0][:, 2])) if len(sol.t_events[0]) \
            else float(sol.y[2].max())
    return sol.y[:, -1], d2max, int(sol.nfev)


def steady_state(p: Driveline, method: str, sigma: float = 100.0,
                 max_periods: int = 3000) -> SmoothResult:
    """Period after period from rest until the period-start state repeats to 1e-6."""
    sd = SmoothDriveline(p, sigma)
    T = 1.0 / p.f
    x, nfev = initial_state(p), 0
    for k in range(1, max_periods + 1):
        x_new, _, n = one_period(sd, method, (k - 1) * T, x)
        nfev += n
        if np.linalg.norm((x_new - x)[ACTIVE]) <= REPEAT_TOL * np.linalg.norm(x_new[ACTIVE]):
            _, d2max, n = one_period(sd, method, (k - 1) * T, x, peaks=True)
            return SmoothResult(True, k, x, d2max, nfev + n)
        x = x_new
    return SmoothResult(False, max_periods, x, float("nan"), nfev)


def period_cost(p: Driveline, method: str, x0: np.ndarray, sigma: float = 100.0,
                repeat: int = 1) -> tuple[list[float], np.ndarray, float]:
    """Wall times of ``repeat`` single periods from ``x0`` (at t = 0), the end state, d2 max."""
    sd = SmoothDriveline(p, sigma)
    times, end, d2max = [], x0, float("nan")
    for _ in range(repeat):
        t = time.perf_counter()
        end, d2max, _ = one_period(sd, method, 0.0, x0, peaks=True)
        times.append(time.perf_counter() - t)
    return times, end, d2max
