"""Periodic steady state of the driveline (Duan & Singh 2006) by shooting.

Checked against things the shooting code did not compute itself:

* a long plain simulation (300 forcing periods from the default initial
  state, no Newton) whose last period gives the same metrics to 1e-8;
* the saltation-matrix Jacobian against central finite differences;
* for a pure-stick orbit, the closed form of eq (9) for max/min/mean/rms of
  delta2 and the Floquet multipliers exp(lambda T) of the stick mode (eq 8);
* the paper's reported behaviour (Sections 6.2 and 6.3).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pwsys
from pwsys.analysis.metrics import segment_stats
from pwsys.analysis.periodic import forcing_period, steady_state

ROOT = Path(__file__).resolve().parents[1]
DRIVELINE = pwsys.load(ROOT / "models" / "driveline.yaml")


def _long_run_stats(params: dict, periods: int) -> dict:
    hm = DRIVELINE.instantiate(params)
    T = forcing_period(hm)
    run = pwsys.simulate(hm, periods * T, t_out=np.array([periods * T]))
    assert run.completed
    return segment_stats(hm, run.segments, (periods - 1) * T, periods * T), run


@pytest.mark.parametrize("f", [4.0, 7.0, 10.0, 25.0])
def test_shooting_matches_long_plain_simulation(f: float) -> None:
    orbit = steady_state(DRIVELINE.instantiate({"f": f}))
    assert orbit.converged and orbit.method == "shooting" and orbit.periods == 1
    long, run = _long_run_stats({"f": f}, 300)
    for name in ("delta2", "delta2_dot", "Tf", "delta1_dot"):
        a, b = orbit.outputs[name], long[name]
        scale = max(abs(a.max), abs(a.min), 1e-3)
        for stat in ("max", "min", "mean", "rms"):
            assert abs(getattr(a, stat) - getattr(b, stat)) <= 1e-8 * scale, (name, stat)
    # The last period of the long run has the orbit's transitions.
    T = orbit.forcing_period
    last = [tr for tr in run.transitions if tr.t >= 299 * T]
    assert [(tr.source, tr.target) for tr in last] == [
        (tr.source, tr.target) for tr in orbit.transitions]


def test_jacobian_matches_finite_differences() -> None:
    hm = DRIVELINE.instantiate({"f": 7})
    orbit = steady_state(hm)
    T = orbit.forcing_period
    run = pwsys.simulate(hm, T, x0=orbit.x0, mode=orbit.mode0, sensitivity=True)
    J = run.jacobian
    for j in (2, 3):  # perturb delta2 and delta2_dot (stick at t0: delta1_dot is held)
        e = 1e-6 * max(1.0, abs(orbit.x0[j]))
        xp, xm = orbit.x0.copy(), orbit.x0.copy()
        xp[j] += e
        xm[j] -= e
        fp = pwsys.simulate(hm, T, x0=xp, mode=orbit.mode0).final_state
        fm = pwsys.simulate(hm, T, x0=xm, mode=orbit.mode0).final_state
        fd = (fp - fm) / (2 * e)
        assert np.allclose(J[:, j], fd, rtol=1e-4, atol=1e-4 * np.abs(J).max())


def test_pure_stick_orbit_matches_eq9() -> None:
    f = 25.0
    p = DRIVELINE.defaults
    orbit = steady_state(DRIVELINE.instantiate({"f": f}))
    assert orbit.converged and orbit.transitions_per_period == 0
    assert orbit.mode_fraction["stick"] == pytest.approx(1.0)
    I1, I2, I3, C, K, Tm, Tp = (p[k] for k in ("I1", "I2", "I3", "C", "K", "Tm", "Tp"))
    Ieq = I3 * (I1 + I2) / (I1 + I2 + I3)
    Teq = Tp * I3 / (I1 + I2 + I3)
    w = 2 * np.pi * f
    amp = Teq / np.hypot(K - Ieq * w**2, C * w)
    d2 = orbit.outputs["delta2"]
    assert d2.max == pytest.approx(Tm / K + amp, rel=1e-10)
    assert d2.min == pytest.approx(Tm / K - amp, rel=1e-10)
    assert d2.mean == pytest.approx(Tm / K, rel=1e-10)
    assert d2.rms == pytest.approx(np.sqrt((Tm / K) ** 2 + amp**2 / 2), rel=1e-10)
    # Floquet multipliers of the stick mode: exp(lambda T), lambda the roots of
    # Ieq s^2 + C s + K = 0 (delta1_dot is held in stick and left out).
    lam = np.roots([Ieq, C, K])
    expected = np.sort(np.abs(np.exp(lam / f)))
    assert orbit.active_states == ("delta2", "delta2_dot")
    assert np.allclose(np.sort(np.abs(orbit.floquet_multipliers)), expected, rtol=1e-9)
    assert orbit.stable


@pytest.mark.parametrize("f_prev, f", [(24.0, 25.0), (18.0, 30.0)])
def test_pure_stick_guess_lands_on_the_fixed_point(f_prev: float, f: float) -> None:
    """From a neighbouring pure-stick orbit the first period map only confirms: the guess
    is moved to the affine stick map's fixed point, which is the eq (9) solution."""
    p = DRIVELINE.defaults
    prev = steady_state(DRIVELINE.instantiate({"f": f_prev}), engine="numpy")
    assert prev.transitions_per_period == 0
    orbit = steady_state(DRIVELINE.instantiate({"f": f}), guess=prev, engine="numpy")
    assert orbit.converged and orbit.iterations == 1 and orbit.residual <= 1e-13
    I1, I2, I3, C, K, Tm, Tp = (p[k] for k in ("I1", "I2", "I3", "C", "K", "Tm", "Tp"))
    Ieq = I3 * (I1 + I2) / (I1 + I2 + I3)
    w = 2 * np.pi * f
    amp = Tp * I3 / (I1 + I2 + I3) / np.hypot(K - Ieq * w**2, C * w)
    assert orbit.outputs["delta2"].max == pytest.approx(Tm / K + amp, rel=1e-10)
    cold = steady_state(DRIVELINE.instantiate({"f": f}), engine="numpy")
    act = [orbit.state_names.index(s) for s in cold.active_states]
    assert np.allclose(orbit.x0[act], cold.x0[act], rtol=1e-10, atol=1e-12)


def test_pure_stick_guess_into_stick_slip_still_converges() -> None:
    """The fixed point of the stick map is only a start when the new orbit slips."""
    prev = steady_state(DRIVELINE.instantiate({"f": 1.8}), engine="numpy")
    assert prev.transitions_per_period == 0
    orbit = steady_state(DRIVELINE.instantiate({"f": 2.0}), guess=prev, engine="numpy")
    cold = steady_state(DRIVELINE.instantiate({"f": 2.0}), engine="numpy")
    assert orbit.converged and orbit.transitions_per_period == cold.transitions_per_period > 0
    # Same orbit; delta1 (held in stick, outside the periodicity condition) is free.
    act = [orbit.state_names.index(s) for s in cold.active_states]
    assert np.allclose(orbit.x0[act], cold.x0[act], rtol=1e-8, atol=1e-10)
    assert orbit.outputs["delta2"].max == pytest.approx(cold.outputs["delta2"].max, rel=1e-10)


def _orbit(**params: float):
    orbit = steady_state(DRIVELINE.instantiate(params))
    assert orbit.converged, orbit.message
    return orbit


def _slips(orbit) -> float:
    return orbit.entries_per_period("slip_pos") + orbit.entries_per_period("slip_neg")


def test_paper_tsf_slips_per_cycle_at_10hz() -> None:
    """Fig 15a: at 10 Hz, Tsf = 250 N m gives 2 slips per cycle, 450 N m gives 1."""
    assert _slips(_orbit(f=10, Tsf=250)) == 2
    assert _slips(_orbit(f=10, Tsf=450)) == 1


def test_paper_negative_slip_disappears_with_large_i2() -> None:
    """Fig 12: at 7 Hz the negative slip disappears when I2 = 0.4 I1."""
    assert _orbit(f=7, I2=0.1 * 0.2).mode_fraction["slip_neg"] > 0
    heavy = _orbit(f=7, I2=0.4 * 0.2)
    assert heavy.mode_fraction["slip_neg"] == 0 and heavy.entries_per_period("slip_neg") == 0
    assert heavy.mode_fraction["slip_pos"] > 0


def test_paper_light_secondary_inertia_stops_more_than_twice() -> None:
    """Fig 11b/d: with I2/I1 = 0.01 the clutch stops more than twice per cycle at 7 Hz."""
    orbit = _orbit(f=7, I2=0.01 * 0.2)
    assert orbit.entries_per_period("stick") > 2


def test_not_periodic_is_reported_honestly() -> None:
    hm = DRIVELINE.instantiate({"f": 7})
    orbit = steady_state(hm, n_max=1, max_periods=3, max_newton=1, tol=1e-300)
    assert not orbit.converged and orbit.method == "none"
    assert "no periodic orbit" in orbit.message


ALTERNATOR = """
model: alternator
description: >
  Relaxes towards +1 for one forcing period, then towards -1 for the next (a
  clock state p counts the period), so the steady state has period 2.
parameters: {w: 6.283185307179586}
states: {x: , p: }
inputs: {s: sin(w*t)}
modes:
  up:
    flow: {x: 1 - x, p: 1}
    transitions: [{to: down, guard: p - 1, direction: rising, reset: {p: 0}}]
  down:
    flow: {x: -1 - x, p: 1}
    transitions: [{to: up, guard: p - 1, direction: rising, reset: {p: 0}}]
initial: {mode: up, state: {p: 0}}
"""


def test_period_two_orbit_is_detected() -> None:
    hm = pwsys.loads(ALTERNATOR).instantiate()
    orbit = steady_state(hm)
    assert orbit.converged and orbit.periods == 2, orbit.message
    assert orbit.transitions_per_period == 1.0
    # Switching at x = +-a with a = (1 - e^-1) / (1 + e^-1) = tanh(1/2) (closed form).
    a = np.tanh(0.5)
    assert orbit.outputs["x"].max == pytest.approx(a, abs=1e-12)
    assert orbit.outputs["x"].min == pytest.approx(-a, abs=1e-12)
    assert orbit.stable
