"""Honest answers at the edges: what does not exist is not reported as a result.

* Den Hartog's undamped Coulomb oscillator at exact resonance (beta = 1,
  F/P = 0.5 < pi/4) grows without bound, by exactly ``(P - 4F/pi) pi / (2k)``
  per half cycle: no steady state, exit 3 with "resonance", and in a sweep the
  point neither converges nor seeds the next one (which then equals its own
  steady state);
* a tolerance below rounding is refused, not turned into a longer "orbit";
* the Zeno window belongs to the dynamics: a long run is not Zeno;
* a sweep says plainly which converged orbits are unstable (summary, CSV, JSON).
"""

from __future__ import annotations

import csv
import inspect
import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
import reference as ref
from helpers import MODELS, TESTS, load_model, run_cli
from test_zeno import BALL

import pwsys

OSCILLATOR = TESTS / "models" / "coulomb_oscillator.yaml"
UNDAMPED = {"c": 0.0, "F": 2.5, "P0": 5.0, "k": 100.0, "m": 1.0}  # F/P = 0.5


def beta_f(beta: float) -> float:
    """Forcing frequency (Hz) of the frequency ratio ``beta`` (omega_n = 10 rad/s)."""
    return beta * 10.0 / (2.0 * math.pi)




# ------------------------------------------------------------------- resonance
def test_den_hartog_resonance_grows_by_the_closed_form() -> None:
    """The reference for what follows: from rest, the slip amplitude grows by
    ``(P - 4F/pi) pi / (2k)`` every half cycle (Den Hartog 1931), without bound."""
    model = pwsys.load(OSCILLATOR)
    T = 2 * math.pi / 10.0
    run = pwsys.simulate(model, 40 * T, params={**UNDAMPED, "f": beta_f(1.0)},
                         t_out=np.linspace(0, 40 * T, 400_001))
    x = run["x"]
    half = len(x) // 80
    peaks = [np.abs(x[k * half:(k + 1) * half]).max() for k in range(60, 80)]
    growth = np.diff(peaks)
    want = (5.0 - 4 * 2.5 / math.pi) * math.pi / (2 * 100.0)
    assert np.allclose(growth, want, rtol=2e-3), (growth, want)


def test_resonance_is_no_steady_state(capsys) -> None:
    orbit = pwsys.steady_state(pwsys.load(OSCILLATOR), params={**UNDAMPED, "f": beta_f(1.0)})
    assert not orbit.converged and orbit.stable is None
    assert orbit.message.startswith("resonance: the response grows without bound")
    assert orbit.outputs["x"].max < 10.0  # one period of the real motion, not 1e14
    args = [f"{k}={v!r}" for k, v in {**UNDAMPED, "f": beta_f(1.0)}.items()]
    rc, out, err = run_cli(capsys, "steady", str(OSCILLATOR),
                           *[a for kv in args for a in ("-p", kv)])
    assert rc == 3, (out, err)
    assert "resonance" in out and "Traceback" not in out + err


def test_resonance_does_not_seed_the_next_sweep_point() -> None:
    model = pwsys.load(OSCILLATOR)
    betas = [0.95, 1.0, 1.05]
    result = pwsys.sweep(model, "f", [beta_f(b) for b in betas], params=UNDAMPED)
    at, after = result.points[1], result.points[2]
    assert not at.converged and "resonance" in at.message
    alone = pwsys.steady_state(model, params={**UNDAMPED, "f": beta_f(1.05)})
    assert after.converged and alone.converged
    assert abs(after.outputs["x"]["max"] - alone.outputs["x"].max) <= 1e-12
    assert result.points[0].converged


def test_a_damped_resonance_is_an_orbit() -> None:
    """With damping the resonant orbit exists and is found (not called a resonance)."""
    orbit = pwsys.steady_state(pwsys.load(OSCILLATOR),
                               params={**UNDAMPED, "c": 0.05, "F": 0.5, "f": beta_f(1.0)})
    assert orbit.converged and orbit.stable


# ------------------------------------------------------------------- tolerance
def test_a_tolerance_below_rounding_is_refused(capsys) -> None:
    model = load_model("driveline")
    with pytest.raises(pwsys.ParameterError, match="below what rounding allows"):
        pwsys.steady_state(model, params={"f": 7.0}, tol=1e-18)
    with pytest.raises(pwsys.ParameterError, match="below what rounding allows"):
        pwsys.sweep(model, "f", [6.0, 7.0], tol=1e-18)
    rc, out, err = run_cli(capsys, "steady", str(MODELS / "driveline.yaml"), "-p", "f=7",
                           "--tol", "1e-18")
    assert rc == 2 and "below what rounding allows" in err and "Traceback" not in err
    # the floor itself is reachable, and the orbit is the period-1 one
    orbit = pwsys.steady_state(model, params={"f": 7.0}, tol=1e-14)
    assert orbit.converged and orbit.periods == 1 and orbit.residual <= 1e-14


@pytest.mark.parametrize("n_max", [0, -3])
def test_n_max_below_one_is_refused(n_max: int) -> None:
    with pytest.raises(pwsys.ParameterError, match="n_max"):
        pwsys.steady_state(load_model("driveline"), params={"f": 7.0}, n_max=n_max)


# ------------------------------------------------------------------------ Zeno
def test_a_long_run_is_not_zeno() -> None:
    """The Zeno window is the model's, not ``1e-9 t_end``: a run to t = 6e8 s goes on
    past t = 0.5 s (it stops at the event bound here, not as "Zeno behaviour")."""
    run = pwsys.simulate(load_model("driveline"), 6e8, dt_out=1e6,
                         options=pwsys.SimOptions(max_events=3000))
    assert run.status == "max_events", run.message
    assert run.final_time > 20.0


# ------------------------------------------------------- attracting, not unstable
def test_a_sweep_reports_the_attracting_orbit(capsys, tmp_path: Path) -> None:
    """Clearance oscillator: continuing along omega lands on unstable orbits (max |mu| up
    to 4.5); the sweep reports the attracting orbit instead. At omega = 0.7 that is the
    motion reached from rest (x max 3.0122, a long plain run's value), not the unstable
    orbit of x max 1.49."""
    model = load_model("clearance")
    values = np.linspace(0.3, 2.0, 171)[32:64]  # one chunk of the 171-point sweep
    result = pwsys.sweep(model, "omega", values)
    assert all(p.stable for p in result.points if p.converged)
    at = result.points[int(np.argmin(np.abs(values - 0.7)))]
    T = 2 * np.pi / 0.7
    run = pwsys.simulate(model, 1500 * T, params={"omega": 0.7},
                         t_out=np.linspace(1490 * T, 1500 * T, 200_001))
    assert at.converged and abs(at.outputs["x"]["max"] - run["x"].max()) <= 1e-6
    csv_path = tmp_path / "s.csv"
    rc, out, err = run_cli(capsys, "sweep", str(MODELS / "clearance.yaml"), "--param",
                           "omega", "--range", "0.62", "0.93", "--num", "32", "--outputs", "x",
                           "--csv", str(csv_path))
    assert rc == 0, err
    rows = list(csv.DictReader(csv_path.open()))
    assert {r["stable"] for r in rows if r["converged"] == "True"} == {"True"}
    assert {r["stable"] for r in rows if r["converged"] == "False"} <= {""}


def test_a_stable_period_2_branch_is_reached_from_the_right() -> None:
    """Clearance, omega 1.0 to 1.04: a stable period-2 orbit (|mu| = 0.73) that the
    forward continuation, coming from motion that does not settle, does not enter; the
    backward pass reaches it. Checked by the orbit's own property: a run from its point
    perturbed by 1e-4 returns to it."""
    model = load_model("clearance")
    values = np.linspace(0.3, 2.0, 171)[64:96]
    result = pwsys.sweep(model, "omega", values, starts=0)  # (the backward pass alone)
    for p in result.points:
        if 0.995 < p.value < 1.045:
            assert p.converged and p.periods == 2 and p.stable, p.value
    p = result.points[int(np.argmin(np.abs(values - 1.0)))]
    T = 2 * np.pi / p.value
    run = pwsys.simulate(model, p.t0 + 400 * T, params={"omega": p.value}, t0=p.t0,
                         x0=np.array(p.x0) + 1e-4, mode=p.mode0, t_out=[p.t0 + 400 * T])
    assert np.max(np.abs(run.final_state - np.array(p.x0))) <= 1e-9


def test_a_coexisting_stable_orbit_is_found_from_other_starts(capsys) -> None:
    """Clearance, omega 0.96-0.98: the motion continued from the left, and the motion
    from rest, do not settle within 400 periods; a stable period-2 orbit (x max 1.31,
    |mu| 0.72) coexists with them. Newton from other starts finds it, the sweep marks the
    point where it entered the branch and continues it. Checked against the independent
    solve_ivp reference: the orbit returns after two periods, its x max is the
    reference's (at the zeros of v), and a start 1e-3 off it is drawn back (it attracts)."""
    model = load_model("clearance")
    values = np.linspace(0.3, 2.0, 171)[64:72]  # 0.94 to 1.01
    found = pwsys.sweep(model, "omega", values)
    window = [i for i, v in enumerate(values) if 0.955 < v < 0.985]
    assert len(window) == 3
    for i in window:
        p = found.points[i]
        assert p.converged and p.periods == 2 and p.stable, (p.value, p.message)
    entered = [p for p in found.points if p.other_start]
    assert entered and all("found from another start" in p.message for p in entered)
    assert all(p.stable for p in found.points if p.converged)

    p = found.points[window[1]]
    T = 2 * np.pi / p.value
    params = {**model.parameters(), "omega": p.value}
    system = ref.clearance(params)
    back = system.run(p.t0, p.t0 + 2 * T, p.x0, p.mode0, zeros={"v": lambda m, t, x: x[1]})
    assert np.max(np.abs(back.final_state - np.array(p.x0))) <= 1e-8
    x_top, _ = back.extremes(lambda m, t, x: x[0], "v")  # at the zeros of v = x'
    assert abs(p.outputs["x"]["max"] - x_top) <= 1e-8
    off = np.array(p.x0) + 1e-3
    later = system.run(p.t0, p.t0 + 40 * T, off, p.mode0)
    assert np.max(np.abs(later.final_state - np.array(p.x0))) <= 1e-5

    orbit = pwsys.steady_state(model, params={"omega": float(values[window[1]])})
    assert orbit.converged and orbit.other_start and orbit.periods == 2 and orbit.stable
    assert "does not settle" in orbit.message
    alone = pwsys.steady_state(model, params={"omega": float(values[window[1]])}, starts=0)
    assert not alone.converged
    rc, out, err = run_cli(capsys, "steady", str(MODELS / "clearance.yaml"), "-p",
                           f"omega={float(values[window[1]])!r}", "--starts", "0")
    assert rc == 3 and "not periodic" in out + err


# --------------------------------------------------------------- bounded searches
def test_a_steady_state_search_is_bounded_by_default(capsys) -> None:
    """f = 1e-6 Hz: one period is 1e6 s of stick-slip (hours of events). The search
    stops at its wall-clock bound, names it, exits 3."""
    model = load_model("driveline")
    t = time.monotonic()
    with pytest.raises(pwsys.SimulationError, match="wall-clock bound of 0.4 s"):
        pwsys.steady_state(model, params={"f": 1e-6}, max_wall=0.4)
    assert time.monotonic() - t < 5
    assert inspect.signature(pwsys.steady_state).parameters["max_wall"].default == 300.0
    rc, out, err = run_cli(capsys, "steady", str(MODELS / "driveline.yaml"), "-p", "f=1e-6",
                           "--max-wall", "0.3")
    assert rc == 3 and "wall-clock bound of 0.3 s" in err and "Traceback" not in err


def test_a_sweep_point_past_its_bound_fails_alone() -> None:
    result = pwsys.sweep(load_model("driveline"), "f", [1e-6, 7.0], max_wall=0.3)
    slow, fine = result.points
    assert slow.method == "error" and "wall-clock bound of 0.3 s" in slow.message
    assert fine.converged


# ---------------------------------------------------------------- smaller honesty


def test_a_ball_without_restitution_does_not_fall_through_the_floor() -> None:
    """e = 0: after the impact v = 0 at x = 0 and gravity pulls the ball below the floor,
    through the guard just crossed: the run stops there and says so (time, mode, guard),
    instead of completing at x = -11.8 m. The closed form: the impact at sqrt(2 h0 / g)."""
    run = pwsys.simulate(pwsys.loads(BALL), 2.0, params={"e": 0.0})
    assert run.status == "left_mode", (run.status, run.message)
    assert "mode fly through the guard 'x'" in run.message
    assert abs(run.final_time - math.sqrt(2 / 9.81)) <= 1e-12
    assert run.x[:, 0].min() >= -1e-12
    bouncing = pwsys.simulate(pwsys.loads(BALL), 1.0, params={"e": 0.5})
    assert bouncing.completed and len(bouncing.transitions) >= 2


def test_the_zeno_time_is_a_json_field(capsys, tmp_path: Path) -> None:
    path = tmp_path / "ball.yaml"
    path.write_text(BALL)
    out = tmp_path / "b.json"
    rc, _, err = run_cli(capsys, "simulate", str(path), "--t-end", "5", "--json", str(out))
    assert rc == 3, err
    doc = json.loads(out.read_text())
    # closed form: the bounces accumulate at sqrt(2 h0/g) (1 + 2e/(1 - e)) = 3 sqrt(2/g)
    assert doc["status"] == "zeno"
    assert abs(doc["zeno_time"] - 3 * math.sqrt(2 / 9.81)) <= 1e-6


def test_a_square_is_never_negative() -> None:
    """``C*(w1 - w3)**2`` (expanded: cross terms, rounding) had minima of -1.1e-13 at
    orbits through zero slip speed; a form positive semidefinite in every mode is >= 0."""
    anchor = "  power_loss: {value: C*(w1 - w3)**2 + Tf*delta1_dot, unit: W}"
    text = (MODELS / "driveline.yaml").read_text()
    assert anchor in text
    text = text.replace(anchor, anchor + "\n  damping_loss: C*(w1 - w3)**2")
    model = pwsys.loads(text, "d.yaml")
    result = pwsys.sweep(model, "f", np.linspace(1, 40, 40))
    assert all(p.converged for p in result.points)
    assert np.all(result.metric("damping_loss", "min") >= 0.0)  # (two were -1.1e-13)
    assert np.all(result.metric("damping_loss", "mean") >= 0.0)
    # a form that does take negative values keeps them
    assert pwsys.steady_state(model, params={"f": 7.0}).outputs["delta2"].min < 0


def test_transition_instants_can_be_sampled_on_both_sides() -> None:
    model = load_model("driveline")
    plain = pwsys.simulate(model, 0.6, dt_out=1e-3)
    run = pwsys.simulate(model, 0.6, dt_out=1e-3, event_samples=True)
    k = len(run.transitions)
    assert k >= 4 and len(run.t) == len(plain.t) + 2 * k
    assert np.all(np.diff(run.t) >= 0)
    regular = np.ones(len(run.t), dtype=bool)
    for tr in run.transitions:
        at = np.flatnonzero(run.t == tr.t)
        left, right = at[0], at[1]
        regular[[left, right]] = False
        assert run.mode_names[run.mode[left]] == tr.source
        assert run.mode_names[run.mode[right]] == tr.target
        assert np.array_equal(run.x[left], tr.state_before)
        assert np.array_equal(run.x[right], tr.state_after)
    assert np.array_equal(run.t[regular], plain.t) and np.array_equal(run.x[regular], plain.x)
    # the friction torque jumps at slip -> stick (Tsf before, the stick torque after)
    tsf = run.parameters["Tsf"]
    for tr in run.transitions:
        if tr.target == "stick":
            left, right = np.flatnonzero(run.t == tr.t)[:2]
            assert abs(run["Tf"][left]) == tsf and abs(run["Tf"][right]) <= tsf


def test_no_zero_length_slips_from_rounding() -> None:
    """Den Hartog's oscillator, beta = 0.3, F/P = 0.5, 60 s: at some breakaways the force
    balance at the located instant is -4e-14 instead of 0, so the slip just entered had a
    negative initial acceleration at the rounding level and returned to stick at once
    (stick -> slip -> stick -> slip at one instant). Each transition now has its own
    instant, and the run matches an independent solve_ivp reference event by event."""
    model = pwsys.load(OSCILLATOR)
    p = {**UNDAMPED, "f": beta_f(0.3)}
    # (from rest the force exceeds the friction: both start slipping)
    run = pwsys.simulate(model, 60.0, params=p, mode="slip_pos")
    times = np.array([tr.t for tr in run.transitions])
    assert run.completed and np.all(np.diff(times) > 0), times[1:][np.diff(times) <= 0]
    w = 2 * math.pi * p["f"]

    def force(t):
        return p["P0"] * np.cos(w * t)

    system = ref.coulomb_element(
        lambda t, x, Ff: np.array([x[1], (force(t) - p["k"] * x[0] - Ff) / p["m"]]),
        lambda t, x: np.zeros(2), lambda t, x: force(t) - p["k"] * x[0], p["F"], 1,
        h_max=0.05, atol=1e-13)
    want = system.run(0.0, 60.0, [0.0, 0.0], "slip_pos")
    assert [(e.source, e.target) for e in want.events] == [
        (tr.source, tr.target) for tr in run.transitions]
    assert np.max(np.abs(want.times - times)) <= 1e-7
