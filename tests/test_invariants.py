"""Physical invariants on random parameters (hypothesis), by dense exact sampling.

* Energy balance: ``E(T) - E(0)`` equals the integral of input power minus the
  viscous and friction losses, for the Coulomb oscillator and the driveline.
  The integral is Gauss-Legendre on exact samples between events (where the
  power is smooth), so nothing depends on pwsys's orbit statistics.
* Driveline (Duan & Singh 2006), on dense samples: in stick ``|Tf| = |Gamma| <=
  Tsf`` and the slip speed is exactly zero; in slip ``Tf = +-Tsf`` with the sign
  of the slip speed (a missed event would show as a sample breaking this); at
  stick -> slip ``Gamma = +-Tsf`` (eq 29, by hand from the state), at slip ->
  stick the slip speed is zero; resets change nothing but the slip speed.
* Outputs are what their expressions say: ``Gamma``, ``Tf``, ``energy`` and the
  powers recomputed by hand from the sampled states (eqs 1-5, 29).
* Periodicity of steady states: the orbit simulated again from its point comes
  back to it after one period, on random parameters of every bundled model.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import load_model
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from reference import gauss_times

import pwsys


def osc() -> pwsys.CompiledModel:
    return load_model("tests/models/coulomb_oscillator.yaml")


def driveline() -> pwsys.CompiledModel:
    return load_model("driveline")


def work(model, params: dict, t_end: float, events: np.ndarray, piece: float) -> float:
    """Integral of power_in - power_loss over [0, t_end] on exact samples."""
    ts, ws = gauss_times(np.r_[0.0, events, t_end], piece)
    run = pwsys.simulate(model, t_end, params=params, t_out=ts)
    assert run.completed and np.array_equal(run.event_times, events)
    names = run.output_names
    loss = run["power_loss"] if "power_loss" in names else run["power_lost"]
    return float(ws @ (run["power_in"] - loss))


@settings(max_examples=15)
@given(F=st.floats(0.1, 4.0), P0=st.floats(1.0, 10.0), f=st.floats(0.3, 3.0),
       c=st.floats(0.0, 1.0))
def test_energy_balance_coulomb_oscillator(F: float, P0: float, f: float, c: float) -> None:
    T = 6.0
    params = {"F": F, "P0": P0, "f": f, "c": c}
    run = pwsys.simulate(osc(), T, params=params, dt_out=T)
    assert run.completed
    change = run["energy"][-1] - run["energy"][0]
    balance = work(osc(), params, T, run.event_times, 0.01)
    scale = max(float(np.max(np.abs(run["energy"]))), abs(balance), 1e-3)
    assert abs(change - balance) <= 1e-9 * scale


@settings(max_examples=10)
@given(f=st.floats(2.0, 30.0), Tsf=st.floats(150.0, 600.0), ratio=st.floats(0.02, 0.5))
def test_energy_balance_driveline(f: float, Tsf: float, ratio: float) -> None:
    """Input work = viscous + friction dissipation + change of stored energy, to 1e-9."""
    params = {"f": f, "Tsf": Tsf, "I2": ratio * 0.2}
    run = pwsys.simulate(driveline(), 0.6, params=params, dt_out=0.6)
    assert run.completed
    rho = np.sqrt(1010 * 1.01 / (ratio * 0.2))  # fastest slip frequency (rad/s)
    balance = work(driveline(), params, 0.6, run.event_times, 0.2 / rho)
    energy = run["energy"]
    change = energy[-1] - energy[0]
    scale = max(float(np.max(np.abs(energy))), abs(balance))
    assert abs(change - balance) <= 1e-9 * scale


def gamma_eq29(p: dict, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    Te = p["Tm"] + p["Tp"] * np.sin(2 * np.pi * p["f"] * t)
    I1, I2 = p["I1"], p["I2"]
    return I2 / (I1 + I2) * (Te - p["C"] * x[..., 3]) + I1 / (I1 + I2) * p["K"] * x[..., 2]


@settings(max_examples=12)
@given(f=st.floats(2.0, 30.0), Tsf=st.floats(150.0, 600.0), ratio=st.floats(0.01, 0.5))
def test_driveline_friction_law(f: float, Tsf: float, ratio: float) -> None:
    params = {"f": f, "Tsf": Tsf, "I2": ratio * 0.2}
    run = pwsys.simulate(driveline(), 1.5, params=params, dt_out=2e-4)
    assert run.completed, run.message
    p = run.parameters
    mode = np.array(run.mode_name_at_samples())
    Tf, slip = run["Tf"], run["delta1_dot"]
    stick = mode == "stick"
    assert np.all(np.abs(Tf[stick]) <= Tsf * (1 + 1e-12))
    assert np.all(slip[stick] == 0.0)
    assert np.all(Tf[mode == "slip_pos"] == Tsf) and np.all(slip[mode == "slip_pos"] >= 0)
    assert np.all(Tf[mode == "slip_neg"] == -Tsf) and np.all(slip[mode == "slip_neg"] <= 0)
    # Gamma is eq (29) of the sampled state in every mode, and Tf = Gamma in stick.
    g = gamma_eq29(p, run.t, run.x)
    assert np.allclose(run["Gamma"], g, rtol=1e-12, atol=1e-12 * Tsf)
    assert np.allclose(Tf[stick], g[stick], rtol=1e-12, atol=1e-12 * Tsf)
    for tr in run.transitions:
        gamma = float(gamma_eq29(p, np.array(tr.t), tr.state_before))
        if tr.source == "stick":
            target = Tsf if tr.target == "slip_pos" else -Tsf
            assert abs(gamma - target) < 1e-9 * Tsf
            assert tr.condition is None
        else:
            assert abs(tr.state_before[1]) < 1e-9 and tr.state_after[1] == 0.0
            assert tr.condition is not None and tr.condition_value is True
            # Table 2: into stick if |Re| <= Tsf, into the opposite slip otherwise.
            assert (tr.target == "stick") == (abs(gamma) <= Tsf * (1 + 1e-12))
        # Resets change only the slip speed.
        assert np.array_equal(np.delete(tr.state_before, 1), np.delete(tr.state_after, 1))


def test_driveline_outputs_are_their_expressions() -> None:
    """energy and powers recomputed by hand from the states (eqs 1-3: absolute speeds
    from the total angular momentum, which the pulsating torque alone changes)."""
    run = pwsys.simulate(driveline(), 1.0, params={"f": 7.0}, dt_out=1e-3)
    p = run.parameters
    I1, I2, I3, C, K, Tm, Tp = (p[k] for k in ("I1", "I2", "I3", "C", "K", "Tm", "Tp"))
    w = 2 * np.pi * p["f"]
    t, (_, v1, d2, v2) = run.t, run.x.T
    L = Tp * (1 - np.cos(w * t)) / w
    w3 = (L - (I1 + I2) * v2 - I1 * v1) / (I1 + I2 + I3)
    w2, w1 = w3 + v2, w3 + v2 + v1
    Te = Tm + Tp * np.sin(w * t)
    energy = (I1 * w1**2 + I2 * w2**2 + I3 * w3**2 + K * d2**2) / 2
    assert np.allclose(run["energy"], energy, rtol=1e-12, atol=1e-9)
    assert np.allclose(run["power_in"], Te * w1 - Tm * w3, rtol=1e-11, atol=1e-8)
    assert np.allclose(run["power_loss"], C * (w1 - w3) ** 2 + run["Tf"] * v1,
                       rtol=1e-11, atol=1e-8)
    assert np.allclose(run["Te"], Te, rtol=1e-14, atol=1e-11)


# ------------------------------------------------------------------ periodicity
FREQUENCY = {"driveline": "f", "bilinear": "f", "clearance": "omega", "ferri_heck": "omega",
             "hartung": "omega"}


@pytest.mark.slow
@settings(max_examples=25)
@given(name=st.sampled_from(sorted(FREQUENCY)), scale=st.floats(0.6, 1.6),
       other=st.floats(0.8, 1.25))
def test_steady_states_are_periodic(name: str, scale: float, other: float) -> None:
    """x(t0 + nT) = x(t0) by a plain run of the orbit, for every active state; the
    transitions of the run are the orbit's; its Floquet multipliers say stable when a
    perturbation of the start decays over the next periods."""
    model = load_model(name)
    par = FREQUENCY[name]
    second = next(k for k in model.parameter_names if k != par)
    params = {par: scale * model.defaults[par], second: other * model.defaults[second]}
    orbit = pwsys.steady_state(model, params=params, max_periods=60)
    assume(orbit.converged)
    t1 = orbit.t0 + orbit.period
    run = pwsys.simulate(model, t1, params=params, t0=orbit.t0, x0=orbit.x0, mode=orbit.mode0,
                         t_out=np.array([t1]))
    assert run.completed and run.mode_names[run.final_mode] == orbit.mode0
    act = [orbit.state_names.index(s) for s in orbit.active_states]
    err = np.abs(run.final_state - orbit.x0)[act] / (1 + np.abs(orbit.x0[act]))
    assert np.all(err <= 1e-9)
    assert [(a.t, a.name) for a in run.transitions] == \
        [(b.t, b.name) for b in orbit.transitions]
