"""The smoothed-friction driveline (Duan & Singh 2006, eqs 14-16) with solve_ivp.

Checked against the exact discontinuous model and the paper's Section 5.6
claims: sigma = 100 is close to the discontinuous response (Fig 6), sigma =
0.5 shows no pure stick, RK45 and a stiff method agree; the smoothed steady
state is found by shooting and matches the exact orbit; the smoothed flow is
eqs (15)-(16) with ``Tf = Tsf tanh(sigma delta1_dot)`` (solve_ivp on the
equations written here gives the same run). A non-linear mode cannot be
entered from a linear one, nor have transitions.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import MODELS, load_model
from scipy.integrate import solve_ivp

import pwsys


def smooth() -> pwsys.CompiledModel:
    return load_model("driveline_smooth")


def exact() -> pwsys.CompiledModel:
    return load_model("driveline")


def test_names_match_the_discontinuous_model() -> None:
    assert set(exact().parameter_names) <= set(smooth().parameter_names)
    assert set(smooth().parameter_names) - set(exact().parameter_names) == {"sigma"}
    assert smooth().state_names == exact().state_names
    assert {"Tf", "Te", "Gamma"} <= set(smooth().output_names)
    assert smooth().smooth and not exact().smooth
    assert smooth().numeric().smooth


def test_smoothed_flow_is_eqs_15_16() -> None:
    """The run equals solve_ivp of eqs (4)-(5) with Tf = Tsf tanh(sigma delta1_dot)."""
    nm = smooth().numeric({"sigma": 10.0}).with_solver(method="LSODA", rtol=1e-10, atol=1e-12)
    p = nm.parameter_values()
    run = pwsys.simulate(nm, 0.1, dt_out=1e-3)
    assert run.completed and not run.transitions
    I1, I2, I3, C, K, Tm, Tp = (p[k] for k in ("I1", "I2", "I3", "C", "K", "Tm", "Tp"))
    al, be, w = I2 / I1, I2 / I3, 2 * np.pi * p["f"]

    def rhs(t, x):
        Te = Tm + Tp * np.sin(w * t)
        Tf = p["Tsf"] * np.tanh(p["sigma"] * x[1])
        u = x[1] + x[3]
        return [x[1], (al * Te - C * al * u + K * x[2] - (1 + al) * Tf) / I2, x[3],
                (be * Tm - C * be * u - (1 + be) * K * x[2] + Tf) / I2]

    ref = solve_ivp(rhs, (0.0, 0.1), nm.x0[0], method="DOP853", rtol=1e-12, atol=1e-13,
                    t_eval=run.t)
    for i, name in enumerate(run.state_names):
        scale = 1.0 + np.max(np.abs(ref.y[i]))
        assert np.max(np.abs(run[name] - ref.y[i])) <= 1e-6 * scale, name
    assert np.allclose(run["Tf"], p["Tsf"] * np.tanh(p["sigma"] * run["delta1_dot"]),
                       rtol=1e-12, atol=1e-9)


def test_sigma_100_is_close_to_the_discontinuous_model() -> None:
    ex = pwsys.simulate(exact(), 1.0, dt_out=1e-3)
    sm = pwsys.simulate(smooth().numeric({"sigma": 100}).with_solver(method="LSODA"), 1.0,
                        dt_out=1e-3)
    assert sm.completed and not sm.transitions and sm.mode_name_at_samples()[-1] == "smooth"
    scale = np.abs(ex["delta2"]).max()
    assert np.abs(sm["delta2"] - ex["delta2"]).max() < 2e-3 * scale


def test_sigma_half_shows_no_pure_stick() -> None:
    nm = smooth().numeric({"sigma": 0.5}).with_solver(method="LSODA")
    run = pwsys.simulate(nm, 1.0, dt_out=1e-3)
    held = np.abs(run["delta1_dot"][run.t > 0.5]) < 1e-3
    assert held.mean() < 0.01  # the discontinuous model sticks ~half the time at 7 Hz
    ex = pwsys.simulate(exact(), 1.0, dt_out=1e-3)
    assert (ex["delta1_dot"][ex.t > 0.5] == 0).mean() > 0.3


def test_the_papers_rk45_and_a_stiff_method_agree() -> None:
    """(RK45 on this stiff flow takes thousands of steps per millisecond: 10 ms here; the
    model's default is LSODA, which switches to a stiff method.)"""
    assert smooth().numeric().structure.solver["method"] == "LSODA"
    rk = pwsys.simulate(smooth().numeric({"sigma": 100}).with_solver(method="RK45"), 0.01,
                        dt_out=1e-3)
    stiff = pwsys.simulate(smooth().numeric({"sigma": 100}).with_solver(method="Radau"), 0.01,
                           dt_out=1e-3)
    assert np.allclose(rk["delta2"], stiff["delta2"], rtol=0, atol=1e-7)


@pytest.mark.slow
def test_smooth_steady_state_by_shooting() -> None:
    orbit = pwsys.steady_state(smooth(), params={"f": 7, "sigma": 100}, method="LSODA")
    assert orbit.converged and orbit.periods == 1 and orbit.method == "shooting"
    assert orbit.record is None and orbit.transitions == []
    ex = pwsys.steady_state(exact(), params={"f": 7})
    assert orbit.outputs["delta2"].max == pytest.approx(ex.outputs["delta2"].max, rel=2e-3)
    assert orbit.stable
    # periodic: one period from its point comes back to it
    run = pwsys.simulate(smooth().numeric({"f": 7, "sigma": 100}).with_solver(method="LSODA"),
                         orbit.t0 + orbit.period, t0=orbit.t0, x0=orbit.x0,
                         t_out=[orbit.t0 + orbit.period])
    assert np.allclose(run.final_state[1:], orbit.x0[1:], rtol=1e-6, atol=1e-6)


def test_sensitivity_is_refused_for_a_smooth_model() -> None:
    with pytest.raises(ValueError, match="linear modes"):
        pwsys.simulate(smooth(), 0.01, sensitivity=True)


def test_nonlinear_mode_with_transitions_is_refused() -> None:
    text = (MODELS / "driveline_smooth.yaml").read_text()
    text = text.replace("    nonlinear: true\n", "    nonlinear: true\n    transitions:\n"
                        "      - {to: smooth, guard: delta1_dot, direction: rising}\n")
    with pytest.raises(pwsys.ModelError, match="non-linear") as exc:
        pwsys.loads(text, "smooth.yaml")
    assert all(d.line is not None for d in exc.value.diagnostics)
