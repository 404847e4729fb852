"""Slip phases against closed-form solutions with a constant friction torque.

What is verified against what
-----------------------------
1. Driveline positive slip (Duan & Singh 2006, eqs (18)-(19), ``Tf = +Tsf``).
   The reference builds the linear system for ``y = (delta1_dot, delta2,
   delta2_dot)`` by hand from the paper's equations (with ``TD = Tm``,
   ``alpha = I2/I1``, ``beta = I2/I3``)::

       I2 delta1'' = alpha Te - C alpha (delta1' + delta2') + K delta2 - (1 + alpha) Tsf
       I2 delta2'' = beta TD - C beta (delta1' + delta2') - (1 + beta) K delta2 + Tsf

   i.e. ``y' = A y + b0 + b1 sin(w t)`` and solves it in closed form: constant
   particular part ``-A^-1 b0``, harmonic part ``Im(Y e^{i w t})`` with the
   phasor ``Y = (i w I - A)^-1 b1``, homogeneous part
   ``V exp(Lambda (t - t0)) V^-1 (y(t0) - y_p(t0))`` from ``scipy.linalg.eig``;
   ``delta1`` integrates the modal form analytically. No ``expm`` (the
   engine's method) is used. The engine starts in mode ``slip_pos`` at
   ``t0`` (also ``t0 != 0``) with a slip speed large enough to stay slipping
   over the window (asserted: no transition); states agree to ``1e-9``
   relative to each state's maximum magnitude, and ``Tf == Tsf``. The end of
   the slip (``delta1_dot = 0``) is located at the closed form's root to
   ``1e-10`` s, with the ``stick`` / ``slip_neg`` choice of Table 2 decided by
   ``Gamma`` of eq (29) at that instant.

2. Classical free Coulomb decay, ``m x'' + k x + F sgn(x') = 0`` with stick
   when ``|k x| <= F`` at a turning point, written in YAML here. From rest at
   ``x0 > F/k`` every half cycle lasts exactly ``pi / wn``
   (``wn = sqrt(k/m)``), the amplitude drops by ``2F/k`` per half cycle
   (``x_n = (-1)^n (x0 - 2 n F / k)``), and the motion stops at the first
   turning point with ``|x| <= F/k``. Event times agree to ``1e-10`` s, turning
   points and the stop position to ``1e-10``; samples between events equal
   ``+-F/k + (x_{n} -+ F/k) cos(wn (t - t_n))``.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from helpers import load_model
from scipy.optimize import brentq

import pwsys

REL = 1e-9


@pytest.fixture(scope="module")
def model() -> pwsys.CompiledModel:
    return load_model("driveline")


class PositiveSlip:
    """Closed-form solution of eqs (18)-(19) from ``x(t0) = (d1, d1', d2, d2')``."""

    def __init__(self, p: dict[str, float], t0: float, x0: np.ndarray):
        I1, I2, I3, C, K = p["I1"], p["I2"], p["I3"], p["C"], p["K"]
        Tm, Tp, Tsf = p["Tm"], p["Tp"], p["Tsf"]
        TD = Tm
        al, be = I2 / I1, I2 / I3
        self.w = 2.0 * np.pi * p["f"]
        # y = (delta1_dot, delta2, delta2_dot)
        self.A = np.array([[-C * al / I2, K / I2, -C * al / I2],
                           [0.0, 0.0, 1.0],
                           [-C * be / I2, -(1.0 + be) * K / I2, -C * be / I2]])
        self.b0 = np.array([(al * Tm - (1.0 + al) * Tsf) / I2, 0.0, (be * TD + Tsf) / I2])
        self.b1 = np.array([al * Tp / I2, 0.0, 0.0])  # times sin(w t)
        self.yc = -np.linalg.solve(self.A, self.b0)
        self.Y = np.linalg.solve(1j * self.w * np.eye(3) - self.A, self.b1)
        self.lam, self.V = scipy.linalg.eig(self.A)
        self.t0, self.d1_0 = t0, float(x0[0])
        y0 = np.asarray(x0[1:], dtype=float)
        self.coef = np.linalg.solve(self.V, y0 - self.yp(np.array([t0]))[:, 0])

    def yp(self, t: np.ndarray) -> np.ndarray:
        """Particular solution, shape (3, len(t))."""
        return self.yc[:, None] + np.imag(self.Y[:, None] * np.exp(1j * self.w * t)[None, :])

    def y(self, t: np.ndarray) -> np.ndarray:
        s = (t - self.t0)[None, :]
        hom = self.V @ (self.coef[:, None] * np.exp(self.lam[:, None] * s))
        return self.yp(t) + np.real(hom)

    def delta1(self, t: np.ndarray) -> np.ndarray:
        s = t - self.t0
        w = self.w
        harm = np.imag(self.Y[0] * (np.exp(1j * w * t) - np.exp(1j * w * self.t0)) / (1j * w))
        hom = self.V[0] @ (self.coef[:, None] * np.expm1(self.lam[:, None] * s[None, :])
                           / self.lam[:, None])
        return self.d1_0 + self.yc[0] * s + harm + np.real(hom)

    def gamma(self, t: np.ndarray, p: dict[str, float]) -> np.ndarray:
        """Eq (29) on the closed form."""
        y = self.y(t)
        Te = p["Tm"] + p["Tp"] * np.sin(self.w * t)
        I1, I2 = p["I1"], p["I2"]
        return I2 / (I1 + I2) * (Te - p["C"] * y[2]) + I1 / (I1 + I2) * p["K"] * y[1]


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# (overrides, x0 = (delta1, delta1_dot, delta2, delta2_dot), t0, t_end)
SLIP_CASES = [
    pytest.param({}, [0.3, 1500.0, 0.35, 1.0], 0.0, 0.3, id="Table 1, f=7, 0.3 s"),
    pytest.param({"f": 3.0}, [-1.0, 2500.0, 0.2, -3.0], 1.234, 1.234 + 0.4,
                 id="f=3, t0=1.234"),
    pytest.param({"Tsf": 50.0}, [0.0, 200.0, 0.05, 0.0], 0.37, 3.37,
                 id="Tsf=50 < Tm: sustained slip, 3 s"),
]


@pytest.mark.parametrize("overrides,x0,t0,t_end", SLIP_CASES)
def test_positive_slip_matches_eigen_closed_form(model, overrides, x0, t0, t_end):
    hm = model.numeric(overrides)
    p = hm.parameter_values()
    x0 = np.array(x0)
    run = pwsys.simulate(hm, t_end, x0=x0, mode="slip_pos", t0=t0, dt_out=1e-4)
    assert run.status == "completed"
    assert run.transitions == [], "left positive slip inside the test window"
    assert set(run.mode_name_at_samples()) == {"slip_pos"}
    assert np.all(run["delta1_dot"] > 0)
    ref = PositiveSlip(p, t0, x0)
    y = ref.y(run.t)
    for i, name in enumerate(["delta1_dot", "delta2", "delta2_dot"]):
        assert rel_err(run[name], y[i]) <= REL, name
    assert rel_err(run["delta1"], ref.delta1(run.t)) <= REL
    np.testing.assert_array_equal(run["Tf"], np.full(len(run.t), p["Tsf"]))
    assert rel_err(run["Gamma"], ref.gamma(run.t, p)) <= REL


def test_closed_form_satisfies_the_paper_equations(model):
    """Self-check of the reference: residuals of eqs (18)-(19) by finite differences."""
    p = model.numeric({}).parameter_values()
    ref = PositiveSlip(p, 0.0, np.array([0.0, 1500.0, 0.35, 1.0]))
    t = np.linspace(0.01, 0.29, 57)
    h = 1e-5
    y, yp, ym = ref.y(t), ref.y(t + h), ref.y(t - h)
    acc1 = (yp[0] - ym[0]) / (2 * h)
    acc2 = (yp[2] - ym[2]) / (2 * h)
    I1, I2, I3, C, K, Tsf = p["I1"], p["I2"], p["I3"], p["C"], p["K"], p["Tsf"]
    Te = p["Tm"] + p["Tp"] * np.sin(2 * np.pi * p["f"] * t)
    r18 = (I2 * acc1 + C * I2 / I1 * (y[0] + y[2]) - K * y[1] + (I1 + I2) / I1 * Tsf
           - I2 / I1 * Te)
    r19 = (I2 * acc2 + C * I2 / I3 * (y[0] + y[2]) + (I2 + I3) / I3 * K * y[1] - Tsf
           - I2 / I3 * p["Tm"])
    assert np.max(np.abs(r18)) < 1e-4 * Tsf and np.max(np.abs(r19)) < 1e-4 * Tsf
    d1 = ref.delta1(t)
    v1 = (ref.delta1(t + h) - ref.delta1(t - h)) / (2 * h)
    assert np.max(np.abs(v1 - y[0])) < 1e-6 * np.max(np.abs(y[0]))
    assert abs(ref.delta1(np.array([0.0]))[0]) < 1e-15 and np.all(np.isfinite(d1))


@pytest.mark.parametrize("x0,t0", [([0.0, 60.0, 0.3, 0.0], 0.0),
                                   ([0.5, 400.0, 0.34, 2.0], 0.05)])
def test_end_of_slip_at_closed_form_root(model, x0, t0):
    """First ``delta1_dot = 0`` of the closed form is the engine's transition time."""
    hm = model.numeric({})
    p = hm.parameter_values()
    x0 = np.array(x0)
    ref = PositiveSlip(p, t0, x0)
    grid = np.linspace(t0, t0 + 1.0, 100_001)
    v = ref.y(grid)[0]
    k = int(np.flatnonzero((v[:-1] > 0) & (v[1:] <= 0))[0])
    t_root = brentq(lambda s: ref.y(np.array([s]))[0, 0], grid[k], grid[k + 1],
                    xtol=1e-15, rtol=1e-15)
    run = pwsys.simulate(hm, t_root + 1e-3, x0=x0, mode="slip_pos", t0=t0, dt_out=1e-3)
    first = run.transitions[0]
    assert first.source == "slip_pos" and first.guard == "delta1_dot"
    assert abs(first.t - t_root) <= 1e-10
    gamma = float(ref.gamma(np.array([t_root]), p)[0])
    assert first.target == ("stick" if gamma >= -p["Tsf"] else "slip_neg")
    # Table 2: delta1 keeps its value, delta1_dot is reset to 0.
    assert first.state_after[1] == 0.0
    assert abs(first.state_after[0] - ref.delta1(np.array([t_root]))[0]) <= REL * max(
        1.0, abs(first.state_after[0]))
    y_root = ref.y(np.array([t_root]))[:, 0]
    np.testing.assert_allclose(first.state_before[2:], y_root[1:], rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------ Coulomb free decay
COULOMB = """
model: coulomb_decay
parameters: {m: 1.3, k: 7.1, F: 0.9, x0: 5.0}
states: {x: {}, v: {}}
flow:
  x: v
  v: (-k*x - Ff)/m
initial: {mode: slip_neg, time: 0, state: {x: x0, v: 0}}
outputs: {Ff: Ff}
modes:
  slip_pos:
    definitions: {Ff: F}
    transitions:
      - {to: stick, guard: v, direction: falling, condition: k*x <= F, reset: {v: 0}, priority: 1}
      - {to: slip_neg, guard: v, direction: falling, condition: k*x > F, reset: {v: 0},
         priority: 2}
  slip_neg:
    definitions: {Ff: -F}
    transitions:
      - {to: stick, guard: v, direction: rising, condition: k*x >= -F, reset: {v: 0},
         priority: 1}
      - {to: slip_pos, guard: v, direction: rising, condition: k*x < -F, reset: {v: 0},
         priority: 2}
  stick:
    terminal: true
    definitions: {Ff: -k*x}
    flow: {x: 0, v: 0}
"""


@pytest.mark.parametrize("params", [
    {},                                   # 20 half cycles
    {"m": 0.4, "k": 25.0, "F": 3.0, "x0": -2.0},
    {"x0": 0.3},                          # stops at the first turning point
])
def test_coulomb_free_decay(params):
    hm = pwsys.loads(COULOMB).numeric(params)
    p = hm.parameter_values()
    m, k, F, x0 = p["m"], p["k"], p["F"], p["x0"]
    if x0 < 0:  # start moving up
        hm = pwsys.loads(COULOMB.replace("mode: slip_neg", "mode: slip_pos")).numeric(params)
    wn = np.sqrt(k / m)
    xs = F / k
    # Turning points x_n = (-1)^n (x0 - 2 n F/k sgn(x0)) until |x_n| <= F/k.
    turning = []
    n = 0
    while True:
        n += 1
        x_n = (-1) ** n * (x0 - 2 * n * xs * np.sign(x0))
        turning.append(x_n)
        if abs(x_n) <= xs:
            break
    t_end = (len(turning) + 2) * np.pi / wn
    run = pwsys.simulate(hm, t_end, dt_out=1e-3)
    assert run.status == "completed"
    trs = run.transitions
    assert len(trs) == len(turning)
    for i, (tr, x_n) in enumerate(zip(trs, turning, strict=True)):
        assert abs(tr.t - (i + 1) * np.pi / wn) <= 1e-10
        assert abs(tr.state_before[0] - x_n) <= 1e-10
        assert abs(tr.state_before[1]) <= 1e-9 * wn * abs(x0)
        assert tr.state_after[1] == 0.0
    assert [tr.target for tr in trs[:-1]] == [
        "slip_pos" if x < 0 else "slip_neg" for x in turning[:-1]]
    assert trs[-1].target == "stick"
    assert run.final_mode == hm.mode_index("stick")
    assert abs(run.final_state[0] - turning[-1]) <= 1e-10 and run.final_state[1] == 0.0
    # Samples between events: x = c_n + (x_{n-1} - c_n) cos(wn (t - t_{n-1})).
    starts = np.r_[0.0, [tr.t for tr in trs]]
    amps = np.r_[x0, turning]
    for i in range(len(trs)):
        sel = (run.t > starts[i]) & (run.t < starts[i + 1])
        c = xs if amps[i] > 0 else -xs  # friction opposes the motion towards zero
        x_ref = c + (amps[i] - c) * np.cos(wn * (run.t[sel] - starts[i]))
        assert np.max(np.abs(run["x"][sel] - x_ref), initial=0.0) <= 1e-10 * abs(x0)
    stuck = run.t > trs[-1].t
    assert np.all(run["x"][stuck] == run.final_state[0])
    np.testing.assert_allclose(run["Ff"][stuck], -k * run.final_state[0], rtol=1e-15)
