"""The plain approach: the driveline written by hand for ``scipy.integrate.solve_ivp``.

This is what a careful user writes without pwsys, straight from the equations
of ``models/driveline.yaml`` (Duan & Singh 2006, eqs 4-5, 8, 29 and Table 2):

* **One linear right-hand side per mode**, ``y' = A y + b0 + bs sin(w t)`` with
  ``A``, ``b0``, ``bs`` built once per frequency (a 4x4 mat-vec per call, no
  Python branches on the mode inside the rhs).
* **Terminal events with a direction** on the switching conditions of the
  current mode only: ``Gamma - Tsf`` rising and ``Gamma + Tsf`` falling while
  stuck, ``delta1_dot`` falling (positive slip) or rising (negative slip)
  while slipping. At a zero slip speed the sign of ``Gamma`` decides stick or
  reverse slip (Table 2), and the slip speed is reset to exactly zero.
* **A restart loop**: after each terminal event ``solve_ivp`` is called again
  in the new mode from the event state, up to the end of the forcing period.
* **Maxima of delta2 from an event** (``delta2_dot`` falling through zero,
  non-terminal), so the orbit's maximum is located by root finding on the
  integrator's own interpolant, not read off the step points.
* ``dense_output=False`` (events use the step interpolant anyway),
  ``max_step = T/8``: far above the steps the tolerances force (the natural
  period is ~1/36 s), only a guard against stepping over a pair of crossings
  in the slow low-frequency cases.
* **Period after period from rest** (the model's initial state, stuck, static
  deflection ``Tm/K``) until the state at successive period starts repeats to
  ``1e-6`` relative (the cyclic clutch angle ``delta1`` is left out: nothing
  restores it).

Nothing here imports pwsys.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

STICK, SLIP_POS, SLIP_NEG = "stick", "slip_pos", "slip_neg"
RTOL, ATOL = 1e-8, 1e-10
REPEAT_TOL = 1e-6
ACTIVE = np.array([False, True, True, True])  # delta1 is cyclic: not in the repeat test


@dataclass(frozen=True)
class Driveline:
    """Table 1 parameters of Duan & Singh (2006); ``f`` in Hz."""

    I1: float = 0.20
    I2: float = 0.02
    I3: float = 6.6
    C: float = 1.0
    K: float = 1010.0
    Tsf: float = 350.0
    Tm: float = 100.0
    Tp: float = 250.0
    f: float = 7.0

    @property
    def omega(self) -> float:
        return 2 * np.pi * self.f

    def gamma(self, t: float, y: np.ndarray) -> float:
        """Torque the clutch must carry to stay stuck (eq 29)."""
        s = self.I1 + self.I2
        te = self.Tm + self.Tp * np.sin(self.omega * t)
        return self.I2 / s * te - self.I2 / s * self.C * y[3] + self.I1 / s * self.K * y[2]


@dataclass
class PlainResult:
    """Outcome of :func:`steady_state`."""

    converged: bool
    periods: int  # forcing periods integrated
    x0: np.ndarray  # state at the start of the last period
    mode0: str
    d2_max: float  # max of delta2 over the last period
    transitions: int  # terminal events in the last period
    solve_ivp_calls: int = 0
    events: list[tuple[float, str]] = field(default_factory=list)


def mode_system(p: Driveline, mode: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``A, b0, bs`` of ``y' = A y + b0 + bs sin(w t)`` for one mode (eqs 4-5, 8)."""
    a, b, c, k, i2 = p.I2 / p.I1, p.I2 / p.I3, p.C, p.K, p.I2
    A = np.zeros((4, 4))
    b0 = np.zeros(4)
    bs = np.zeros(4)
    A[2, 3] = 1.0
    if mode == STICK:
        # Tf = Gamma: substitute eq 29 into the delta2 equation; delta1_dot stays 0.
        s = p.I1 + p.I2
        A[3, 2] = (-(1 + b) * k + p.I1 / s * k) / i2
        A[3, 3] = (-c * b - p.I2 / s * c) / i2
        b0[3] = (b * p.Tm + p.I2 / s * p.Tm) / i2
        bs[3] = p.I2 / s * p.Tp / i2
        return A, b0, bs
    tf = p.Tsf if mode == SLIP_POS else -p.Tsf
    A[0, 1] = 1.0
    A[1, 1] = -c * a / i2
    A[1, 3] = -c * a / i2
    A[1, 2] = k / i2
    b0[1] = (a * p.Tm - (1 + a) * tf) / i2
    bs[1] = a * p.Tp / i2
    A[3, 1] = -c * b / i2
    A[3, 3] = -c * b / i2
    A[3, 2] = -(1 + b) * k / i2
    b0[3] = (b * p.Tm + tf) / i2
    return A, b0, bs


def _events(p: Driveline, mode: str) -> list:
    """Terminal switching events of ``mode`` (with direction) and the delta2-maximum event."""

    def d2_peak(t, y):
        return y[3]

    d2_peak.terminal, d2_peak.direction = False, -1
    if mode == STICK:
        def to_pos(t, y):
            return p.gamma(t, y) - p.Tsf

        def to_neg(t, y):
            return p.gamma(t, y) + p.Tsf

        to_pos.terminal, to_pos.direction = True, 1
        to_neg.terminal, to_neg.direction = True, -1
        return [d2_peak, to_pos, to_neg]

    def zero_slip(t, y):
        return y[1]

    zero_slip.terminal, zero_slip.direction = True, (-1 if mode == SLIP_POS else 1)
    return [d2_peak, zero_slip]


def _next_mode(p: Driveline, mode: str, which: int, t: float, y: np.ndarray) -> str:
    """Table 2: the mode entered when event ``which`` of ``mode`` fires."""
    if mode == STICK:
        return SLIP_POS if which == 1 else SLIP_NEG
    g = p.gamma(t, y)
    if mode == SLIP_POS:
        return STICK if g >= -p.Tsf else SLIP_NEG
    return STICK if g <= p.Tsf else SLIP_POS


def _entry_mode(p: Driveline, t: float, y: np.ndarray) -> str:
    """Mode at zero slip speed from the sign of the torque (used at the first instant)."""
    g = p.gamma(t, y)
    return SLIP_POS if g > p.Tsf else SLIP_NEG if g < -p.Tsf else STICK


def one_period(p: Driveline, t0: float, y0: np.ndarray, mode: str,
               systems: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
               max_events: int = 10_000) -> tuple[np.ndarray, str, float, int, int]:
    """Integrate one forcing period with a restart at every transition.

    Returns the end state and mode, the max of delta2 over the period, the
    number of transitions and the number of ``solve_ivp`` calls.
    """
    T = 1.0 / p.f
    t_end = t0 + T
    w = p.omega
    t, y = t0, y0.copy()
    d2max = max(y0[2], -np.inf)
    n_tr = calls = 0
    while t < t_end:
        A, b0, bs = systems[mode]

        def rhs(tt, yy, A=A, b0=b0, bs=bs):
            return A @ yy + b0 + bs * np.sin(w * tt)

        sol = solve_ivp(rhs, (t, t_end), y, method="RK45", rtol=RTOL, atol=ATOL,
                        events=_events(p, mode), dense_output=False, max_step=T / 8)
        calls += 1
        if not sol.success:
            raise ArithmeticError(f"solve_ivp at t={t:g}: {sol.message}")
        d2max = max(d2max, float(sol.y[2].max()))
        if len(sol.t_events[0]):
            d2max = max(d2max, float(sol.y_events[0][:, 2].max()))
        if sol.status != 1:  # reached t_end
            return sol.y[:, -1], mode, d2max, n_tr, calls
        which = next(i for i in range(1, len(sol.t_events)) if len(sol.t_events[i]))
        t_ev, y_ev = float(sol.t_events[which][0]), sol.y_events[which][0].copy()
        if t_ev <= t:
            raise ArithmeticError(f"event at the restart instant t={t:.17g} in {mode}")
        new = _next_mode(p, mode, which, t_ev, y_ev)
        y_ev[1] = 0.0  # reset: the slip speed is exactly zero at every switch
        t, y, mode = t_ev, y_ev, new
        n_tr += 1
        if n_tr > max_events:
            raise ArithmeticError(f"more than {max_events} transitions in one period")
    return y, mode, d2max, n_tr, calls


def initial_state(p: Driveline) -> np.ndarray:
    """At rest, stuck, under the mean load (the model's initial state)."""
    return np.array([0.0, 0.0, p.Tm / p.K, 0.0])


def steady_state(p: Driveline, max_periods: int = 3000) -> PlainResult:
    """Integrate period after period from rest until the period-start state repeats.

    Converged when ``|x_k - x_{k-1}| <= 1e-6 |x_k|`` on (delta1_dot, delta2,
    delta2_dot); the d2 max is that of the last period integrated.
    """
    systems = {m: mode_system(p, m) for m in (STICK, SLIP_POS, SLIP_NEG)}
    T = 1.0 / p.f
    x, mode = initial_state(p), STICK
    calls = 0
    for k in range(1, max_periods + 1):
        t0 = (k - 1) * T  # no drift: period starts from the count, not a running sum
        x_new, mode_new, d2max, n_tr, c = one_period(p, t0, x, mode, systems)
        calls += c
        gap = np.linalg.norm((x_new - x)[ACTIVE])
        converged = gap <= REPEAT_TOL * np.linalg.norm(x_new[ACTIVE])
        x, mode = x_new, mode_new
        if converged:
            return PlainResult(True, k, x, mode, d2max, n_tr, calls)
    return PlainResult(False, max_periods, x, mode, d2max, n_tr, calls)
