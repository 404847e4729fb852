"""Pure stick of the driveline against the closed form of eq (8), transient included.

What is verified against what
-----------------------------
In pure stick (Duan & Singh 2006, Sec. 4 and 5.4) ``I1`` and ``I2`` move as one
body and ``delta = delta2`` obeys eq (8)::

    I_eq d'' + C d' + K d = Tm + T_eq sin(w t),
    I_eq = I3 (I1 + I2) / (I1 + I2 + I3),   T_eq = Tp I3 / (I1 + I2 + I3).

The reference is written by hand from the textbook solution of the
underdamped oscillator: the particular part of eq (9)/(10)
(``Tm/K + A sin(w t - psi)``, ``A = T_eq / sqrt((K - I_eq w^2)^2 + (C w)^2)``,
``psi = atan2(C w, K - I_eq w^2)``) plus the homogeneous part of eq (28),
``exp(-gamma t) (B1 cos(ws t) + B2 sin(ws t))`` with ``gamma = C / (2 I_eq)``,
``ws = sqrt(K / I_eq - gamma^2)``, and ``B1, B2`` fixed by the model's
initial condition ``delta2(0) = Tm/K``, ``delta2'(0) = 0``.

Asserted, from ``models/driveline.yaml`` and its default initial condition:

* no transition over the run, and the closed form itself predicts no slip
  (``max |Gamma| < Tsf``);
* ``delta2`` and ``delta2_dot`` equal the closed form to ``1e-9`` relative to
  their maximum magnitude, on 2 s and on 30 s runs, on the uniform output
  grid and on arbitrary (non-uniform) sample times;
* ``delta1`` and ``delta1_dot`` stay at zero;
* the output ``Tf`` equals ``Gamma`` of eq (29) evaluated on the closed form,
  and ``|Tf| <= Tsf`` at every sample;
* at Table 1 values with f = 1 Hz the closed form's ``Gamma`` reaches ``Tsf``:
  the first transition is ``stick -> slip_pos`` at the closed form's first
  root of ``Gamma - Tsf`` (to 1e-10 s).

Pure stick at Table 1 values (Tsf = 350 N m) holds only below about 1 Hz
(the quasi-static peak of ``Gamma`` is already 342.6 N m), so f = 0.5 Hz
and 0.25 Hz are used with Table 1; the 1-3 Hz cases raise ``Tsf``.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import load_model
from scipy.optimize import brentq

import pwsys

REL = 1e-9

# (parameter overrides, label): every case must stay in pure stick.
STICK_CASES = [
    ({"f": 0.5}, "Table 1, f = 0.5 Hz"),
    ({"f": 0.25}, "Table 1, f = 0.25 Hz"),
    ({"f": 1.0, "Tsf": 380.0}, "f = 1 Hz, Tsf = 380"),
    ({"f": 2.0, "Tsf": 450.0}, "f = 2 Hz, Tsf = 450"),
    ({"f": 3.0, "Tsf": 500.0}, "f = 3 Hz, Tsf = 500"),
]


@pytest.fixture(scope="module")
def model() -> pwsys.CompiledModel:
    return load_model("driveline")


def eq8_solution(p: dict[str, float], t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``delta(t)`` and ``delta'(t)`` of eq (8) from ``delta(0) = Tm/K``, ``delta'(0) = 0``."""
    I1, I2, I3, C, K = p["I1"], p["I2"], p["I3"], p["C"], p["K"]
    Tm, Tp, w = p["Tm"], p["Tp"], 2.0 * np.pi * p["f"]
    I_eq = I3 * (I1 + I2) / (I1 + I2 + I3)
    T_eq = Tp * I3 / (I1 + I2 + I3)
    # Particular solution, eqs (9)-(10).
    A = T_eq / np.sqrt((K - I_eq * w ** 2) ** 2 + (C * w) ** 2)
    psi = np.arctan2(C * w, K - I_eq * w ** 2)
    # Homogeneous solution, eq (28) with t_d = 0 (underdamped: K / I_eq > gamma^2).
    gamma = C / (2.0 * I_eq)
    assert K / I_eq > gamma ** 2
    ws = np.sqrt(K / I_eq - gamma ** 2)
    # delta(0) = Tm/K - A sin(psi) + B1 = Tm/K;  delta'(0) = A w cos(psi) - gamma B1 + ws B2 = 0.
    B1 = A * np.sin(psi)
    B2 = (gamma * B1 - A * w * np.cos(psi)) / ws
    decay = np.exp(-gamma * t)
    cs, sn = np.cos(ws * t), np.sin(ws * t)
    delta = Tm / K + A * np.sin(w * t - psi) + decay * (B1 * cs + B2 * sn)
    delta_dot = (A * w * np.cos(w * t - psi)
                 + decay * ((ws * B2 - gamma * B1) * cs - (ws * B1 + gamma * B2) * sn))
    return delta, delta_dot


def eq29_gamma(p: dict[str, float], t: np.ndarray, delta: np.ndarray,
               delta_dot: np.ndarray) -> np.ndarray:
    """Torque needed to stick, eq (29), with ``Te = Tm + Tp sin(2 pi f t)``."""
    I1, I2 = p["I1"], p["I2"]
    Te = p["Tm"] + p["Tp"] * np.sin(2.0 * np.pi * p["f"] * t)
    return (I2 / (I1 + I2) * Te - I2 / (I1 + I2) * p["C"] * delta_dot
            + I1 / (I1 + I2) * p["K"] * delta)


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("overrides,label", STICK_CASES, ids=[c[1] for c in STICK_CASES])
@pytest.mark.parametrize("t_end", [2.0, 30.0])
def test_stick_matches_eq8_with_transient(model, overrides, label, t_end):
    hm = model.numeric(overrides)
    p = hm.parameter_values()
    run = pwsys.simulate(hm, t_end, dt_out=1e-3)
    assert run.status == "completed"
    assert run.transitions == [], f"{label}: the clutch slipped"
    assert set(run.mode_name_at_samples()) == {"stick"}
    t = run.t
    assert t[0] == 0.0 and abs(t[-1] - t_end) < 1e-9 and len(t) == round(t_end / 1e-3) + 1
    delta, delta_dot = eq8_solution(p, t)
    # The closed form itself says: pure stick, with margin.
    gamma_cf = eq29_gamma(p, t, delta, delta_dot)
    assert np.max(np.abs(gamma_cf)) < p["Tsf"]
    assert rel_err(run["delta2"], delta) <= REL
    assert rel_err(run["delta2_dot"], delta_dot) <= REL
    assert np.all(run["delta1"] == 0.0) and np.all(run["delta1_dot"] == 0.0)
    # Tf is Gamma of eq (29) while sticking, and never exceeds the capacity.
    assert rel_err(run["Tf"], gamma_cf) <= REL
    assert rel_err(run["Gamma"], gamma_cf) <= REL
    assert np.all(np.abs(run["Tf"]) <= p["Tsf"])


@pytest.mark.parametrize("overrides,label", STICK_CASES[:1] + STICK_CASES[-1:],
                         ids=[STICK_CASES[0][1], STICK_CASES[-1][1]])
def test_stick_matches_eq8_at_arbitrary_times(model, overrides, label):
    """Non-uniform sample times (the per-sample ``expm`` path) over a 30 s run."""
    hm = model.numeric(overrides)
    rng = np.random.default_rng(8)
    t_out = np.sort(np.r_[0.0, rng.uniform(0.0, 30.0, 400), 30.0])
    run = pwsys.simulate(hm, 30.0, t_out=t_out)
    assert run.transitions == []
    np.testing.assert_array_equal(run.t, t_out)
    delta, delta_dot = eq8_solution(hm.parameter_values(), t_out)
    assert rel_err(run["delta2"], delta) <= REL
    assert rel_err(run["delta2_dot"], delta_dot) <= REL


def test_initial_condition_is_the_default_stick_state(model):
    hm = model.numeric({"f": 0.5})
    p = hm.parameter_values()
    assert hm.mode_names[hm.structure.initial_mode] == "stick" and hm.structure.t0 == 0.0
    np.testing.assert_array_equal(hm.x0[0], [0.0, 0.0, p["Tm"] / p["K"], 0.0])
    d0, v0 = eq8_solution(p, np.array([0.0]))
    assert abs(d0[0] - p["Tm"] / p["K"]) < 1e-15 and abs(v0[0]) < 1e-13


def test_stick_to_slip_onset_at_closed_form_root(model):
    """Table 1 at f = 1 Hz: eq (8)'s Gamma first reaches Tsf; slip starts exactly there."""
    hm = model.numeric({"f": 1.0})
    p = hm.parameter_values()

    def excess(t: float) -> float:
        d, v = eq8_solution(p, np.array([t]))
        return float(eq29_gamma(p, np.array([t]), d, v)[0] - p["Tsf"])

    grid = np.linspace(0.0, 5.0, 50_001)
    d, v = eq8_solution(p, grid)
    g = eq29_gamma(p, grid, d, v) - p["Tsf"]
    k = int(np.flatnonzero((g[:-1] < 0) & (g[1:] >= 0))[0])
    t_root = brentq(excess, grid[k], grid[k + 1], xtol=1e-15, rtol=1e-15)
    run = pwsys.simulate(hm, 5.0, dt_out=1e-3)
    first = run.transitions[0]
    assert (first.source, first.target) == ("stick", "slip_pos")
    assert abs(first.t - t_root) <= 1e-10
    # Up to the onset the samples are the closed form.
    before = run.t < first.t
    d_b, v_b = eq8_solution(p, run.t[before])
    assert rel_err(run["delta2"][before], d_b) <= REL
    assert rel_err(run["delta2_dot"][before], v_b) <= REL
    # The state is continuous through the transition (no reset on stick -> slip).
    np.testing.assert_array_equal(first.state_before, first.state_after)
