"""No missed events, exact event times: pwsys against hand-written hybrid references.

The references (``tests/reference.py``) are the paper's equations written again
by hand -- the driveline (eqs 4, 5, 8, 29, Table 2), the bi-linear system (eqs
32-35, 40), the backlash oscillator, Ferri & Heck's damper (eqs 49-50) and
Hartung's absorber (eqs 51-52) -- integrated by ``solve_ivp`` (DOP853, rtol
1e-12) with its own event location. On random parameters and random initial
states (hypothesis):

* the same transitions (source, target) in the same order over the whole
  window: no event missed, none invented; event times within 1e-7 s (over
  many impacts of a lightly damped system the two runs' rounding grows);
* event by event, from the reference's state inside each of its pieces of
  flow, pwsys finds exactly the next transition, at the reference's time to
  1e-10 s (the reference's own accuracy is ~1e-12 s): exact event times,
  free of what earlier events accumulated;
* every event is located: the hand-written guard, evaluated on pwsys's state
  at the event, is zero to ~1e-10 of its scale, and so is pwsys's own
  ``guard_value``;
* the state at the end of the window agrees.

Cases where the reference passes close to a grazing contact (a guard's local
extremum within 1e-5 of zero, relative to its range) are left out
(``assume``): there an arbitrarily small difference decides whether a
transition happens, and the reference has no event iteration.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import reference as ref
from helpers import load_model
from hypothesis import assume, currently_in_test_context, given, note, settings
from hypothesis import strategies as st

import pwsys

T_TOL = 1e-7  # over the window
T_LOCAL = 1e-10  # event by event
GRAZE = 1e-5


def not_grazing(want: ref.Run) -> None:
    """Leave out a random case that passes close to grazing; a fixed case must not."""
    margin = want.min_guard_margin()
    if currently_in_test_context():
        assume(margin > GRAZE)
    else:
        assert margin > GRAZE, margin


def compare(run: pwsys.Trajectory, want: ref.Run, guard_of: Callable[[str, str], Callable],
            scale: float, state_scale: np.ndarray, model: pwsys.NumericModel) -> None:
    """Transitions, event times, event residuals and the final state agree; and event
    by event from the reference's states."""
    assert run.status == "completed", run.message
    got = [(tr.source, tr.target) for tr in run.transitions]
    expected = [(e.source, e.target) for e in want.events]
    if currently_in_test_context():
        note(f"pwsys {got}\nreference {expected}")
    assert got == expected
    if got:
        dt = np.abs(run.event_times - want.times)
        assert dt.max() <= T_TOL, dt.max()
    for tr in run.transitions:
        g = guard_of(tr.source, tr.guard)
        assert abs(g(tr.t, tr.state_before)) <= 1e-10 * scale, (tr, g(tr.t, tr.state_before))
        assert abs(tr.guard_value) <= 1e-10 * scale, tr
    err = np.abs(run.final_state - want.final_state) / state_scale
    assert err.max() <= 1e-6, err
    # Event by event: from a quarter into each reference piece to just past its end.
    times = want.times
    for k, e in enumerate(want.events):
        piece = want.pieces[k]
        t_start = piece.t0 + 0.25 * (piece.t1 - piece.t0)
        gap = (times[k + 1] - e.t) if k + 1 < len(times) else 1.0
        t_stop = e.t + min(1e-6, 0.5 * gap)
        local = pwsys.simulate(model, t_stop, t0=t_start, x0=piece.sol(t_start),
                               mode=piece.mode, t_out=np.array([t_stop]))
        assert [(tr.source, tr.target) for tr in local.transitions] == [(e.source, e.target)]
        assert abs(local.transitions[0].t - e.t) <= T_LOCAL, (k, local.transitions[0].t - e.t)


# ------------------------------------------------------------------------ driveline
def driveline_guard(p: dict) -> Callable[[str, str], Callable]:
    I1, I2, C, K = p["I1"], p["I2"], p["C"], p["K"]

    def gamma(t, x):
        Te = p["Tm"] + p["Tp"] * np.sin(2 * np.pi * p["f"] * t)
        return I2 / (I1 + I2) * (Te - C * x[3]) + I1 / (I1 + I2) * K * x[2]

    def guard_of(source: str, text: str):
        if text == "Gamma - Tsf":
            return lambda t, x: gamma(t, x) - p["Tsf"]
        if text == "Gamma + Tsf":
            return lambda t, x: gamma(t, x) + p["Tsf"]
        assert text == "delta1_dot"
        return lambda t, x: x[1] * p["I2"]  # N m s: comparable with the torques' scale

    return guard_of


def run_driveline(params: dict, t_end: float, x0=None, mode=None):
    dl = load_model("driveline")
    nm = dl.numeric(params)
    p = nm.parameter_values()
    x0 = nm.x0[0] if x0 is None else np.asarray(x0, float)
    mode = "stick" if mode is None else mode
    want = ref.driveline(p).run(0.0, t_end, x0, mode)
    not_grazing(want)
    run = pwsys.simulate(nm, t_end, x0=x0, mode=mode, t_out=np.array([t_end]))
    scale = np.array([1.0, 1.0, p["Tp"] / p["K"], 10.0]) + np.abs(want.final_state)
    compare(run, want, driveline_guard(p), p["Tsf"] + p["Tp"] + p["Tm"], scale, nm)
    return run


@pytest.mark.slow
@settings(max_examples=10)
@given(f=st.floats(2.0, 30.0), Tsf=st.floats(150.0, 600.0), ratio=st.floats(0.02, 0.5),
       Tp=st.floats(150.0, 450.0))
def test_driveline_from_rest(f: float, Tsf: float, ratio: float, Tp: float) -> None:
    run_driveline({"f": f, "Tsf": Tsf, "I2": ratio * 0.2, "Tp": Tp}, min(0.6, 4.0 / f))


@pytest.mark.slow
@settings(max_examples=10)
@given(f=st.floats(1.0, 40.0), d2=st.floats(-0.3, 0.6), v1=st.floats(-30.0, 30.0),
       v2=st.floats(-30.0, 30.0), t_scale=st.floats(1.0, 3.0))
def test_driveline_from_arbitrary_states(f: float, d2: float, v1: float, v2: float,
                                         t_scale: float) -> None:
    """From any state, in the mode its slip speed says (stick at zero speed)."""
    mode = "stick" if v1 == 0 else ("slip_pos" if v1 > 0 else "slip_neg")
    if mode == "stick":
        # A stuck state must be admissible: |Gamma(0)| < Tsf (else it leaves at once).
        p = load_model("driveline").defaults
        gamma0 = (p["I2"] * (p["Tm"] - p["C"] * v2) + p["I1"] * p["K"] * d2) / (p["I1"] + p["I2"])
        assume(abs(gamma0) < 0.99 * p["Tsf"])
    run_driveline({"f": f}, min(0.5, t_scale / f), x0=[0.0, v1, d2, v2], mode=mode)


def test_driveline_default_run_matches_reference() -> None:
    """Table 1 at 7 Hz for half a second: dozens of events, all at the reference's times."""
    run = run_driveline({}, 0.5)
    assert len(run.transitions) >= 15
    assert {tr.target for tr in run.transitions} == {"stick", "slip_pos", "slip_neg"}


# ------------------------------------------------------------------------- bilinear
def run_bilinear(params: dict, t_end: float) -> pwsys.Trajectory:
    nm = load_model("bilinear").numeric(params)
    p = nm.parameter_values()
    want = ref.bilinear(p).run(0.0, t_end, nm.x0[0], "stick")
    not_grazing(want)
    run = pwsys.simulate(nm, t_end, t_out=np.array([t_end]))
    K, Tsf = p["K"], p["Tsf"]

    def guard_of(source: str, text: str):
        if source == "stick":
            sign = -1.0 if text.endswith("- Tsf") else 1.0
            return lambda t, x: K * x[2] + sign * Tsf
        return lambda t, x: x[1] * p["I1"]

    scale = np.array([1.0, 10.0, Tsf / K, 10.0]) + np.abs(want.final_state)
    compare(run, want, guard_of, Tsf + p["Tp"] + p["Tm"], scale, nm)
    return run


@pytest.mark.slow
@settings(max_examples=8)
@given(f=st.floats(2.0, 25.0), Tsf=st.floats(120.0, 500.0), C=st.floats(0.3, 3.0),
       Tp=st.floats(150.0, 400.0))
def test_bilinear_random(f: float, Tsf: float, C: float, Tp: float) -> None:
    run_bilinear({"f": f, "Tsf": Tsf, "C": C, "Tp": Tp}, min(0.6, 4.0 / f))


def test_bilinear_default_run_matches_reference() -> None:
    run = run_bilinear({}, 0.6)
    assert {tr.target for tr in run.transitions} == {"stick", "slip_pos", "slip_neg"}


# ------------------------------------------------------------------------ clearance
def run_clearance(params: dict, periods: float, x0=None, mode=None) -> pwsys.Trajectory:
    nm = load_model("clearance").numeric(params)
    p = nm.parameter_values()
    x0 = nm.x0[0] if x0 is None else np.asarray(x0, float)
    mode = "contact_pos" if mode is None else mode
    t_end = periods * 2 * np.pi / p["omega"]
    want = ref.clearance(p).run(0.0, t_end, x0, mode)
    not_grazing(want)
    run = pwsys.simulate(nm, t_end, x0=x0, mode=mode, t_out=np.array([t_end]))
    b = p["b"]

    def guard_of(source: str, text: str):
        return (lambda t, x: x[0] - b) if text == "x - b" else (lambda t, x: x[0] + b)

    compare(run, want, guard_of, b, np.array([b, b]) + np.abs(want.final_state), nm)
    return run


@pytest.mark.slow
@settings(max_examples=10)
@given(F0=st.floats(-0.3, 0.3), F1=st.floats(0.05, 0.6), omega=st.floats(0.3, 2.0),
       c=st.floats(0.01, 0.3), x0=st.floats(-2.0, 2.0), v0=st.floats(-1.0, 1.0))
def test_clearance_random(F0: float, F1: float, omega: float, c: float, x0: float,
                          v0: float) -> None:
    # (A start on a flank, |x0| = b, is an entry-rule case the reference cannot take: its
    # event search sees the zero at the start; the entry rules are tested elsewhere.)
    assume(abs(abs(x0) - 1.0) > 1e-3)
    mode = "free" if abs(x0) < 1 else ("contact_pos" if x0 > 0 else "contact_neg")
    run_clearance({"F0": F0, "F1": F1, "omega": omega, "c": c}, 4.0, x0=[x0, v0], mode=mode)


def test_clearance_default_run_matches_reference() -> None:
    run = run_clearance({}, 6.0)
    assert {tr.target for tr in run.transitions} == {"free", "contact_pos", "contact_neg"}


# -------------------------------------------------------- the two paper benchmarks
@pytest.mark.parametrize(("name", "params", "periods"), [
    ("ferri_heck", {}, 4.0), ("ferri_heck", {"omega": 1.3, "f": 3.0}, 4.0),
    ("hartung", {}, 4.0), ("hartung", {"rho_s": 0.5, "omega": 0.8}, 4.0),
])
def test_friction_benchmarks_match_reference(name: str, params: dict, periods: float) -> None:
    nm = load_model(name).numeric(params)
    p = nm.parameter_values()
    system = {"ferri_heck": ref.ferri_heck, "hartung": ref.hartung}[name](p)
    t_end = periods * 2 * np.pi / p["omega"]
    want = system.run(0.0, t_end, nm.x0[0], "stick")
    not_grazing(want)
    run = pwsys.simulate(nm, t_end, t_out=np.array([t_end]))
    cap = p.get("rho_s", 1.0)
    if name == "ferri_heck":
        gamma = lambda t, x: p["p"] * (x[2] - x[0])  # noqa: E731
        speed = 1
    else:
        gamma = lambda t, x: p["c"] * (x[1] - x[3]) + x[0] - x[2]  # noqa: E731
        speed = 3

    def guard_of(source: str, text: str):
        if source == "stick":
            sign = -1.0 if "- " in text else 1.0
            return lambda t, x: gamma(t, x) + sign * cap
        return lambda t, x: x[speed]

    assert len(want.events) >= 4
    compare(run, want, guard_of, 1.0 + cap, 1.0 + np.abs(want.final_state), nm)


@pytest.mark.parametrize(("x0", "mode", "first"), [
    (-1.0, "contact_neg", 0.0078),  # on the back flank, moving away: no event at t0
    (1.0, "contact_pos", 0.0),      # on the drive flank, moving out: leaves at t0
])
def test_a_start_on_a_flank_follows_the_entry_rule(x0: float, mode: str, first: float) -> None:
    """A guard at zero on entry fires only if the flow points out of the mode. From
    x = +-b with v = -0.002 under the load 0.5 cos t the mass turns at v = 0 and comes
    back across the flank at t = 2 m v0 / F(0) = 0.0078 s (to first order)."""
    run = pwsys.simulate(load_model("clearance"), 1.0, params={"F0": 0.0, "F1": 0.5,
                                                                "omega": 1.0, "c": 0.25},
                         x0=[x0, -0.001953125], mode=mode)
    te = run.event_times
    assert te[0] == pytest.approx(first, abs=1e-4)
    if first == 0.0:
        assert [(t.source, t.target) for t in run.transitions[:2]] == [
            ("contact_pos", "free"), ("free", "contact_pos")]
        assert te[1] == pytest.approx(0.0078, abs=1e-4)
    else:
        assert (run.transitions[0].source, run.transitions[0].target) == ("contact_neg", "free")


def test_a_breakaway_at_equal_static_and_kinetic_friction_stays_slipping() -> None:
    """Found on random parameters: at breakaway (Gamma = Tsf, so the slip's rate is
    zero), the event time's uncertainty (1e-14 s) moved the slip acceleration beyond
    its rounding, and pwsys fell straight back to stick and stayed there with
    Gamma > Tsf. The rate is now taken as zero within what it changes over that
    uncertainty, and the next derivative (Gamma rising) keeps the slip going."""
    params = {"I1": 0.125, "I2": 0.0625, "I3": 1.0, "C": 1.0, "K": 200.0, "Tsf": 50.0,
              "Tp": 268.0, "f": 7.0}
    # The initial state (Gamma = Tm > Tsf) lies in positive slip: start the reference
    # there, as pwsys does at t0.
    x0 = load_model("driveline").numeric(params).x0[0]
    run = run_driveline(params, 3.0, x0=x0, mode="slip_pos")
    assert not any(tr.immediate for tr in run.transitions)
