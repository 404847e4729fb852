"""Composed models (elements as parallel regions, torsional networks) against what
was written by hand from the paper: the derived stick torque is the paper's
Gamma (eq 29), the transitions are Table 2's, and runs, steady states and sweeps
agree with the hand-written model's to rounding; the backlash element against
the hand-written clearance model; invariants of every clutch of a composed
chain on a dense time grid (stuck: zero slip, torque within the static limit;
slipping: the kinetic torque against the slip; free: no torque)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from helpers import MODELS, TESTS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pwsys

ELEMENTS = TESTS / "good_models" / "driveline_elements.yaml"
NETWORK = "driveline_network"
NAMES = {"stick": "stuck", "slip_pos": "forward", "slip_neg": "backward"}


def _sym(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def _eq29(d2: str, d2dot: str) -> sp.Expr:
    I1, I2, C, K, Te = (_sym(n) for n in ("I1", "I2", "C", "K", "Te"))
    return I2 / (I1 + I2) * Te - I2 / (I1 + I2) * C * _sym(d2dot) + I1 / (I1 + I2) * K * _sym(d2)


@pytest.mark.parametrize(("path", "torque", "d2", "d2dot"), [
    (ELEMENTS, "Tf", "delta2", "delta2_dot"),
    (NETWORK, "tcc_tau", "K_phi_rel", "K_w_rel")])
def test_the_derived_stick_torque_is_the_papers_gamma(path, torque, d2, d2dot) -> None:
    model = pwsys.load(path)
    derived = model.spec.modes["stuck"].definitions[torque].raw
    assert sp.simplify(derived - _eq29(d2, d2dot)) == 0
    # Table 2: stick -> slip where |Gamma| reaches Tsf, with the sign deciding the way.
    trs = model.spec.modes["stuck"].transitions
    assert [(t.target, t.direction) for t in trs] == [("forward", "rising"),
                                                      ("backward", "falling")]
    Tsf = _sym("Tsf")
    assert sp.simplify(trs[0].guard.raw - (_eq29(d2, d2dot) - Tsf)) == 0


def _times(run: pwsys.Trajectory) -> tuple[np.ndarray, list[str]]:
    return (np.array([t.t for t in run.transitions]),
            [NAMES.get(t.target, t.target) for t in run.transitions])


@pytest.mark.parametrize("path", [ELEMENTS, NETWORK])
def test_a_composed_driveline_runs_as_the_hand_written_one(path) -> None:
    hand, composed = pwsys.load("driveline"), pwsys.load(path)
    d2 = "delta2" if path == ELEMENTS else "K_phi_rel"
    t_out = np.linspace(0, 20, 4001)
    a = pwsys.simulate(hand, 20.0, params={"f": 7}, t_out=t_out)
    b = pwsys.simulate(composed, 20.0, params={"f": 7}, t_out=t_out)
    (ta, na), (tb, nb) = _times(a), _times(b)
    assert len(ta) == 838 and na == nb
    assert np.max(np.abs(ta - tb)) <= 1e-12
    assert np.max(np.abs(a.x[:, a.state_names.index("delta2")]
                         - b.x[:, b.state_names.index(d2)])) <= 1e-12


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(I1=st.floats(0.05, 1.0), I2=st.floats(0.005, 0.1), I3=st.floats(1.0, 10.0),
       C=st.floats(0.0, 5.0), K=st.floats(200.0, 3000.0), Tsf=st.floats(50.0, 500.0),
       Tp=st.floats(50.0, 400.0), f=st.floats(2.0, 20.0))
def test_the_network_driveline_matches_the_paper_on_random_parameters(**p) -> None:
    hand, composed = pwsys.load("driveline"), pwsys.load(NETWORK)
    a = pwsys.simulate(hand, 3.0, params=p)
    b = pwsys.simulate(composed, 3.0, params=p)
    (ta, na), (tb, nb) = _times(a), _times(b)
    assert na == nb
    if len(ta):
        assert np.max(np.abs(ta - tb)) <= 1e-9


def test_steady_states_and_sweeps_of_the_network_are_the_papers() -> None:
    hand, composed = pwsys.load("driveline"), pwsys.load(NETWORK)
    a = pwsys.sweep(hand, "f", [3.0, 7.0, 12.0])
    b = pwsys.sweep(composed, "f", [3.0, 7.0, 12.0])
    mods = lambda pt: np.sort([abs(complex(*m)) for m in pt.floquet_multipliers])  # noqa: E731
    for pa, pb in zip(a.points, b.points, strict=True):
        assert pa.stable and pb.stable
        assert pa.transitions_per_period == pb.transitions_per_period >= 2
        # The network's extra state (the rigid-body speed) is cyclic: the same multipliers.
        assert np.allclose(mods(pa), mods(pb), atol=1e-9)
        sa, sb = pa.outputs["delta2"], pb.outputs["K_phi_rel"]
        assert abs(sa["max"] - sb["max"]) <= 1e-10 and abs(sa["min"] - sb["min"]) <= 1e-10
        assert abs(pa.outputs["Tf"]["rms"] - pb.outputs["tcc_tau"]["rms"]) <= 1e-9


CLEARANCE_ELEMENTS = """
model: clearance_elements
parameters:
  m: {value: 1.0, positive: true}
  c: {value: 0.05, min: 0}
  k: {value: 1.0, positive: true}
  b: {value: 1.0, positive: true}
  F0: 0.1
  F1: 0.2
  omega: {value: 0.6, positive: true}
states: {x: {unit: m}, v: {unit: m/s}}
inputs: {F: F0 + F1*cos(omega*t)}
flow: {x: v, v: (F - c*v - Fk)/m}
outputs: {Fk: Fk}
initial: {state: {x: b + F0/k, v: 0}}
elements:
  mesh: {type: backlash, angle: x, torque: Fk, stiffness: k, backlash: 2*b}
"""


@pytest.mark.parametrize("omega", [0.6, 0.9, 1.5])
def test_the_backlash_element_is_the_hand_written_clearance(omega: float) -> None:
    hand = pwsys.load("clearance")
    composed = pwsys.loads(CLEARANCE_ELEMENTS, "clearance_elements.yaml")
    a = pwsys.simulate(hand, 300.0, params={"omega": omega})
    b = pwsys.simulate(composed, 300.0, params={"omega": omega})
    ta, tb = np.array([t.t for t in a.transitions]), np.array([t.t for t in b.transitions])
    assert len(ta) > 20 and [t.target for t in a.transitions] == [
        t.target for t in b.transitions]
    assert np.max(np.abs(ta - tb)) <= 1e-10


def test_every_clutch_of_coupled_clutches_obeys_its_law_between_events() -> None:
    """Dense check of the friction law on the composed CoupledClutches run: an
    invariant computed from the outputs alone, not from the composer."""
    model = pwsys.load("coupled_clutches")
    assert model.spec.regions[0][0] == "clutch1"
    t = np.linspace(0, 1.5, 15001)
    run = pwsys.simulate(model, 1.5, t_out=t)
    p = {"fn_max": 20.0, "mu": 0.5, "peak": 1.1}
    normal = {"clutch1": p["fn_max"] * np.cos(2 * np.pi * 0.2 * t),
              "clutch2": p["fn_max"] * (t > 0.4), "clutch3": p["fn_max"] * (t > 0.9)}
    names = list(run.state_names) + list(run.output_names)
    sig = np.column_stack([run.x, run.y])
    col = lambda n: sig[:, names.index(n)]  # noqa: E731
    modes = [model.mode_names[int(m)].split("__") for m in run.mode]
    checked = set()
    for k, c in enumerate(("clutch1", "clutch2", "clutch3")):
        slip, tau = col(f"{c}_w_rel"), col(f"{c}_tau")
        kinetic = p["mu"] * normal[c]
        for i, m in enumerate(modes):
            if np.min(np.abs(t[i] - np.array([0.4, 0.9]))) < 1e-12:
                continue  # at a step itself the sample may show either side
            mode = m[k]
            if mode == "stuck":
                assert slip[i] == 0.0 and abs(tau[i]) <= p["peak"] * kinetic[i] + 1e-9
            elif mode == "forward":
                assert slip[i] >= -1e-12 and abs(tau[i] - kinetic[i]) <= 1e-9
            elif mode == "backward":
                assert slip[i] <= 1e-12 and abs(tau[i] + kinetic[i]) <= 1e-9
            else:
                assert tau[i] == 0.0 and normal[c][i] <= 1e-9
            checked.add((c, mode))
    assert {("clutch1", "stuck"), ("clutch1", "forward"), ("clutch1", "free"),
            ("clutch2", "stuck"), ("clutch3", "forward")} <= checked


def _network(draw_edges: list[tuple[str, int, int]], n: int, grounded: bool) -> str:
    inertias = ", ".join(f"J{i}: {{inertia: {0.5 + 0.3 * i}, speed: {3.0 - i}}}"
                         for i in range(1, n + 1))
    groups: dict[str, list[str]] = {"springs": [], "dampers": [], "clutches": [],
                                    "backlash": []}
    for k, (kind, a, b) in enumerate(draw_edges):
        ends = f"[J{a}, {'ground' if b == 0 else f'J{b}'}]"
        field = {"springs": "stiffness: 40", "dampers": "damping: 0.7",
                 "clutches": "kinetic: 2.0, static: 2.4",
                 "backlash": "stiffness: 60, damping: 0.3, backlash: 0.1"}[kind]
        groups[kind].append(f"    e{k}: {{between: {ends}, {field}}}")
    body = "\n".join(f"  {kind}:\n" + "\n".join(lines) for kind, lines in groups.items()
                     if lines)
    ground = "\n    g: {between: [J1, ground], stiffness: 25}" if grounded else ""
    if grounded:
        body = body.replace("  springs:\n", "  springs:" + ground + "\n") if groups[
            "springs"] else body + "\n  springs:" + ground
    return f"""model: random_network
inputs: {{drive: 3*sin(2*pi*1.3*t), load: 0.5 + 0.8*cos(2*pi*0.7*t)}}
network:
  inertias: {{{inertias}}}
  torques: {{J1: drive, J{n}: -load}}
{body}
"""


@st.composite
def networks(draw) -> str:
    n = draw(st.integers(2, 4))
    kinds = st.sampled_from(["springs", "dampers", "clutches", "backlash"])
    edges = []
    for i in range(2, n + 1):  # a random tree, then a spare spring or damper
        edges.append((draw(kinds), draw(st.integers(1, i - 1)), i))
    if draw(st.booleans()):
        edges.append((draw(st.sampled_from(["springs", "dampers"])), 1, n))
    return _network(edges, n, draw(st.booleans()))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=networks())
def test_random_networks_balance_their_energy(text: str) -> None:
    """The equations pwsys writes for a random network conserve energy: the change of
    the kinetic and spring energy equals the work of the torques less what the
    dampers, clutches and backlash took (trapezoid on a dense grid between events),
    whatever the derived stick torques and the mode changes."""
    try:
        model = pwsys.loads(text, "random_network.yaml")
    except pwsys.ModelError as exc:  # a loop of clutches is refused, and only that
        assert "closes a loop" in str(exc)
        return
    t = np.linspace(0.0, 4.0, 40001)
    run = pwsys.simulate(model, 4.0, t_out=t, event_samples=True)
    assert run.status == "completed", run.message
    names = list(run.output_names)
    y = run.y
    e, pin, ploss = (y[:, names.index(k)] for k in ("energy", "power_in", "power_loss"))
    tt = run.t
    work = np.concatenate([[0.0], np.cumsum(np.diff(tt) * (pin - ploss)[1:] / 2
                                           + np.diff(tt) * (pin - ploss)[:-1] / 2)])
    scale = np.max(np.abs(e)) + np.max(np.abs(work)) + 1.0
    assert np.max(np.abs(e - e[0] - work)) <= 1e-5 * scale


def test_a_composed_run_gives_each_elements_mode_track(capsys, tmp_path) -> None:
    from helpers import run_cli

    run = pwsys.simulate(pwsys.load("coupled_clutches"), 1.5, t_out=np.linspace(0, 1.5, 15001))
    tracks = run.element_modes()
    assert list(tracks) == ["clutch1", "clutch2", "clutch3", "step2", "step3"]
    # Each element's track changes exactly where its transitions say.
    for el, track in tracks.items():
        changes = [tr.t for tr in run.transitions if tr.name.startswith(el + " ")
                   or f", {el} " in tr.name]
        flips = [run.t[i] for i in range(1, len(track)) if track[i] != track[i - 1]]
        assert len(flips) == len(changes), el
        assert all(0 <= a - b <= 1.0001e-4 for a, b in zip(flips, changes, strict=True))
    rc, out, err = run_cli(capsys, "simulate", "coupled_clutches", "--t-end", "1.5",
                           "--json", "-")
    assert rc == 0, err
    import json

    doc = json.loads(out)
    assert doc["samples"]["element_modes"]["clutch1"][-1] == "free"
    assert pwsys.simulate(pwsys.load("driveline"), 0.1).element_modes() == {}


def _parallel(statics: list[float]) -> str:
    """A hub J0 driven by 10 sin(2 pi t) N m, with a clutch (kinetic 1 N m) to each of
    ``len(statics)`` shafts; every inertia 1 kg m^2, all at rest (every clutch stuck)."""
    n = len(statics)
    inertias = ", ".join(f"J{i}: {{inertia: 1}}" for i in range(n + 1))
    clutches = "\n".join(f"    c{i}: {{between: [J0, J{i}], kinetic: 1, static: {s}}}"
                         for i, s in enumerate(statics, 1))
    return (f"model: parallel{n}\ninputs: {{drive: 10*sin(2*pi*t)}}\nnetwork:\n"
            f"  inertias: {{{inertias}}}\n  torques: {{J0: drive}}\n  clutches:\n{clutches}\n")


def test_parallel_clutches_break_loose_where_the_closed_form_says() -> None:
    """Stuck, each of three clutches carries drive/4. Two of static 1.5 N m break loose
    together at drive = 6 N m (neither alone is consistent: the other would then carry
    more than its limit); slipping, they pass 1 N m each and the third (static 3 N m)
    carries (drive - 2)/2, breaking loose at drive = 8 N m. Three equal ones break loose
    together at drive = 6 N m (their guards are one)."""
    run = pwsys.simulate(pwsys.loads(_parallel([1.5, 1.5, 3.0]), "parallel3.yaml"), 0.3)
    assert run.status == "completed", run.message
    first, second = run.transitions[:2]
    assert first.name == "c1 stuck->forward, c2 stuck->forward"
    assert abs(first.t - np.arcsin(0.6) / (2 * np.pi)) <= 1e-12
    assert second.name == "c3 stuck->forward"
    assert abs(second.t - np.arcsin(0.8) / (2 * np.pi)) <= 1e-12
    assert not first.alternatives and not second.alternatives
    run = pwsys.simulate(pwsys.loads(_parallel([1.5, 1.5, 1.5]), "parallel3.yaml"), 0.3)
    assert run.status == "completed", run.message
    first = run.transitions[0]
    assert first.target == "forward__forward__forward"
    assert abs(first.t - np.arcsin(0.6) / (2 * np.pi)) <= 1e-12


def test_an_event_with_no_consistent_continuation_stops_the_run_and_says_so() -> None:
    """Statics 1.5, 1.6, 1.6 N m: at drive = 6 N m the first clutch reaches its limit, but
    slipping alone it leaves (6 - 1)/3 N m on each other, with the second also
    (6 - 2)/2: only all three breaking loose at once is consistent, which pwsys does not
    generate (one other at most). The run stops there with status ``inconsistent`` and
    names the instant, the combination and the elements; it never goes on with a clutch
    stuck beyond its static limit, and analyses say so."""
    text = _parallel([1.5, 1.6, 1.6])
    run = pwsys.simulate(pwsys.loads(text, "parallel3.yaml"), 1.0)
    assert run.status == "inconsistent"
    assert abs(run.final_time - np.arcsin(0.6) / (2 * np.pi)) <= 1e-12
    assert run.transitions == []
    assert "stuck__stuck__stuck" in run.message and "(elements c1, c2, c3)" in run.message
    assert f"t={run.final_time:.12g}" in run.message
    with pytest.raises(pwsys.SimulationError, match="no consistent continuation"):
        pwsys.steady_state(pwsys.loads(text, "parallel3.yaml"))


ENGAGE = """model: engage
parameters:
  Fn: {value: 10, unit: N, description: normal force once engaged (no declared sign)}
network:
  inertias: {J1: {inertia: 1, speed: 5}, J2: {inertia: 1}}
  clutches:
    c: {between: [J1, J2], normal: Fn*press, mu: 0.1}
elements:
  press: {type: schedule, times: [0.1], values: [0, 1]}
"""


@pytest.mark.parametrize(("Fn", "slip_at_1s"), [(10.0, 5.0 - 2 * 1.0 * 0.9),
                                                (-10.0, 5.0), (0.0, 5.0)])
def test_an_engagement_is_judged_for_the_parameters_of_the_run(Fn, slip_at_1s) -> None:
    """A clutch pressed by Fn at 0.1 s, Fn a parameter of no declared sign: whether it
    engages is part of the event's condition, judged for the run's parameters (not decided
    once for the defaults). Pressed (Fn = 10 N, mu 0.1) it passes 1 N m, and the slip of
    the unit inertias falls by 2 rad/s^2 for 0.9 s; with Fn <= 0 it stays free."""
    model = pwsys.loads(ENGAGE, "engage.yaml")
    run = pwsys.simulate(model, 1.0, params={"Fn": Fn})
    assert run.status == "completed", run.message
    assert [t.t for t in run.transitions] == [0.1]
    assert run.element_modes()["c"][-1] == ("forward" if Fn > 0 else "free")
    assert abs(run.x[-1, run.state_names.index("c_w_rel")] - slip_at_1s) <= 1e-12


def test_an_initial_mode_derived_for_the_defaults_is_refused_where_the_state_disagrees(
        capsys) -> None:
    """CoupledClutches starts with clutch1 slipping forward (J1 at w0 = 10 rad/s, J2 at
    rest). With w0 = -10 the slip is negative: the combination derived for the defaults
    does not hold, and the run is refused with the reason (it used to start 'forward' and
    reset the slip of -10 rad/s to zero at once)."""
    from helpers import run_cli

    model = pwsys.load("coupled_clutches")
    assert pwsys.simulate(model, 0.2, params={"w0": 3.0}).status == "completed"
    with pytest.raises(pwsys.ParameterError, match="clutch clutch1 starts in mode 'forward'"):
        pwsys.simulate(model, 0.2, params={"w0": -10.0})
    rc, _, err = run_cli(capsys, "simulate", "coupled_clutches", "-p", "w0=-10", "--t-end", "1")
    assert rc == 2 and "initial.modes" in err


def _chain(n: int) -> str:
    """``n`` inertias in a chain of ``n - 1`` clutches (weaker down the chain), the first
    driven, the last held by a spring to ground."""
    inertias = ", ".join(f"J{i}: {{inertia: {0.6 + 0.1 * i}, speed: {2.0 if i == 1 else 0}}}"
                         for i in range(1, n + 1))
    clutches = "\n".join(f"    c{i}: {{between: [J{i}, J{i + 1}], kinetic: {4.0 - 0.4 * i:.2f}, "
                         f"static: {5.0 - 0.5 * i:.2f}}}" for i in range(1, n))
    return (f"model: chain{n}\ninputs: {{drive: 20*sin(2*pi*2*t)}}\nnetwork:\n"
            f"  inertias: {{{inertias}}}\n  torques: {{J1: drive}}\n  clutches:\n{clutches}\n"
            f"  springs:\n    k: {{between: [J{n}, ground], stiffness: 30}}\n")


def test_a_chain_of_eight_generates_only_the_combinations_its_run_reaches() -> None:
    """Seven clutches have 3^7 = 2187 combinations. Loaded, the model has its initial one
    generated and the others it leads to as names; a 2 s run generates those it enters,
    and the equations pwsys wrote for them balance energy on a dense grid (the work of
    the drive less what the clutches took is the change of kinetic and spring energy)."""
    model = pwsys.loads(_chain(8), "chain8.yaml")
    generated = lambda: sum(not m.unexplored for m in model.spec.modes.values())  # noqa: E731
    assert generated() == 1 and not model.complete
    t = np.linspace(0.0, 2.0, 40001)
    run = pwsys.simulate(model, 2.0, t_out=t, event_samples=True)
    assert run.status == "completed", run.message
    reached = {tr.target for tr in run.transitions} | {run.mode_names[run.mode[0]]}
    assert len(run.transitions) >= 10 and {"c1", "c7"} <= {
        tr.name.split()[0] for tr in run.transitions}
    assert generated() == len(reached) < 60  # of 2187
    names = list(run.output_names)
    e, pin, ploss = (run.y[:, names.index(k)] for k in ("energy", "power_in", "power_loss"))
    net = pin - ploss
    work = np.concatenate([[0.0], np.cumsum(np.diff(run.t) * (net[1:] + net[:-1]) / 2)])
    assert np.max(np.abs(e - e[0] - work)) <= 1e-5 * (np.max(np.abs(e)) + 1.0)
    # Generating on the way changes nothing: the same run once everything it needs exists.
    again = pwsys.simulate(model.numeric(), 2.0, t_out=t)
    assert [(a.t, a.name) for a in again.transitions] == [
        (b.t, b.name) for b in run.transitions]


def test_a_numeric_model_packed_before_its_combinations_are_generated_says_so() -> None:
    numbers = pwsys.loads(_chain(4), "chain4.yaml").numeric()
    with pytest.raises(pwsys.SimulationError, match="not generated when this numeric model "
                                                    "was packed"):
        pwsys.simulate(numbers, 2.0)
    model = pwsys.loads(_chain(4), "chain4.yaml").explore_all()
    assert model.complete and len(model.mode_names) == 27
    assert pwsys.simulate(model.numeric(), 2.0).status == "completed"


@pytest.mark.subprocess
def test_a_composed_model_sweeps_in_worker_processes_as_in_this_one() -> None:
    """Workers get the packed model; where one of them reaches a combination not generated
    yet, this process generates it and the sweep runs again: the results are the serial
    sweep's."""
    text = (MODELS / "driveline_network.yaml").read_text()
    values = np.linspace(4.0, 12.0, 6)
    parallel = pwsys.sweep(pwsys.loads(text, "network_a.yaml"), "f", values, workers=2)
    serial = pwsys.sweep(pwsys.loads(text, "network_b.yaml"), "f", values)
    for a, b in zip(parallel.points, serial.points, strict=True):
        assert a.converged and b.converged
        assert a.sequence == b.sequence
        assert a.outputs["K_phi_rel"]["max"] == b.outputs["K_phi_rel"]["max"]


def _geared_linear(f: float) -> tuple[complex, complex]:
    """The driveline with backlash, clutch stuck and mesh in contact, as a linear 3-dof
    system written here (J1+J2 locked, K to the gear, the mesh km, cm to J3, the fluid path
    C from J1 to J3): the complex amplitudes of the spring's and the mesh's deflections
    under the pulsating torque Tp (Table 1 values, models/driveline_backlash.yaml)."""
    I1, I2, Ig, I3, C, K, km, cm, Tp = 0.2, 0.02, 0.05, 6.6, 1.0, 1010.0, 1e4, 2.0, 250.0
    w = 2 * np.pi * f
    mass = np.diag([I1 + I2, Ig, I3])
    stiff = np.array([[K, -K, 0], [-K, K + km, -km], [0, -km, km]])
    damp = np.array([[C, 0, -C], [0, cm, -cm], [-C, -cm, cm + C]])
    X = np.linalg.solve(-w**2 * mass + 1j * w * damp + stiff, np.array([Tp, 0, 0]))
    return X[0] - X[1], X[1] - X[2]


def test_the_geared_driveline_loses_mesh_contact_below_the_linear_theory_edge() -> None:
    """A new result (docs/composition.md): the driveline with a backlash mesh. Above the
    frequency where the linear response's mesh deflection amplitude reaches the mean
    load's (Tm/km), the mesh stays on its drive flank and the clutch stuck: the steady
    state is the linear one (its spring deflection amplitude is the closed form's), and
    ``boundaries`` finds that edge; just below it the mesh leaves contact every period;
    lower down the clutch slips too and the gear strikes both flanks."""
    from scipy.optimize import brentq

    model = pwsys.load("driveline_backlash")
    edge = brentq(lambda f: abs(_geared_linear(f)[1]) - 100.0 / 1e4, 19.0, 20.5, xtol=1e-13)
    found = pwsys.boundaries(model, "f", 15.0, 25.0)
    assert abs(found.intervals[-1][1] - edge) <= 1e-9
    for f in (edge + 0.05, 25.0, 40.0):
        orbit = pwsys.steady_state(model, params={"f": f})
        assert orbit.converged and orbit.sequence == ()
        k = orbit.outputs["K_phi_rel"]
        assert abs((k.max - k.min) / 2 - abs(_geared_linear(f)[0])) <= 1e-9 * abs(
            _geared_linear(f)[0])
    below = pwsys.steady_state(model, params={"f": edge - 0.3})
    assert below.converged and "mesh contact_pos->free" in below.sequence
    low = pwsys.steady_state(model, params={"f": 8.0})
    assert low.converged and {"tcc stuck->forward", "mesh free->contact_neg"} <= {
        s.split(",")[0] for s in low.sequence}


IMPACT_ELEMENTS = """model: impact_elements
parameters:
  m:     {value: 1.0, positive: true}
  c:     {value: 0.1, min: 0}
  k:     {value: 1.0, positive: true}
  A:     {value: 0.5, min: 0}
  d:     {value: 1.0, positive: true}
  e:     {value: 0.8, positive: true, max: 1}
  omega: {value: 0.5, positive: true}
states: {x: {}, v: {}}
inputs: {F: A*cos(omega*t)}
flow: {x: v, v: (F - c*v - k*x - Fs)/m}
elements:
  stop: {type: impact, angle: x, speed: v, torque: Fs, upper: d, restitution: e}
"""


@pytest.mark.parametrize("params", [{"A": 2.0, "omega": 0.8}, {"A": 1.5, "omega": 1.3, "e": 0.6}])
def test_an_impact_element_is_the_hand_written_impact_oscillator(params) -> None:
    """The stop as an element: the impulse through the force channel ``Fs`` that turns v
    into -e v at x = d. Over 200 s the same impacts as models/impact.yaml's, at the same
    times, with the same states after them."""
    hand = pwsys.simulate(pwsys.load("impact"), 200.0, params=params)
    composed = pwsys.simulate(pwsys.loads(IMPACT_ELEMENTS, "impact_elements.yaml"), 200.0,
                              params=params)
    assert hand.status == composed.status == "completed"
    assert len(hand.transitions) == len(composed.transitions) > 20
    for a, b in zip(hand.transitions, composed.transitions, strict=True):
        assert abs(a.t - b.t) <= 1e-12 and b.name == "stop impact"
        assert np.allclose(a.state_after, b.state_after, rtol=0, atol=1e-12)


@pytest.mark.parametrize("e", [1.0, 0.7, 0.25])
def test_two_inertias_collide_as_newtons_law_says(e: float) -> None:
    """J1 (1 kg m^2, 1 rad/s) catches J2 (2 kg m^2, at rest) after 0.5 rad of relative
    travel: momentum is kept and the relative speed reverses times e, so
    w1 = (1 - 2e)/3 and w2 = (1 + e)/3 afterwards; a clutch between J2 and a third
    inertia, stuck before, passes no impulse and slips afterwards."""
    text = f"""model: collide
network:
  inertias: {{J1: {{inertia: 1, speed: 1}}, J2: {{inertia: 2}}, J3: {{inertia: 1}}}}
  stops:
    s: {{between: [J1, J2], upper: 0.5, restitution: {e}}}
  clutches:
    c: {{between: [J2, J3], kinetic: 1.0e-6, static: 2.0e-6}}
"""
    run = pwsys.simulate(pwsys.loads(text, "collide.yaml"), 0.6, t_out=[0.0, 0.5, 0.6])
    assert run.status == "completed", run.message
    first = run.transitions[0]
    assert first.t == pytest.approx(0.5, abs=1e-12)
    assert first.name == "s impact, c stuck->forward"
    after = dict(zip(run.state_names, first.state_after, strict=True))
    w3 = after["J3_w"]
    w2 = w3 + after["c_w_rel"]
    w1 = w2 + after["s_w_rel"]
    assert abs(w3) <= 1e-12
    assert abs(w1 - (1 - 2 * e) / 3) <= 1e-12 and abs(w2 - (1 + e) / 3) <= 1e-12


def test_an_impact_can_make_a_clutch_that_held_break_loose_at_once() -> None:
    """J1 (1 rad/s) strikes J2 (2 kg m^2) with e = 0.5: w1 = 0, w2 = 0.5 rad/s afterwards
    (the damper to J3 passes no impulse). The damper (10 N m s/rad) then pulls J3 with
    5 N m; held together, J3 and J4 would need 2.5 N m through the clutch, above its static
    1 N m: the clutch breaks loose at the impact's instant, and J3 gains (5 - 0.5)/1 rad/s^2
    on J4's 0.5."""
    text = """model: collide_damped
network:
  inertias: {J1: {inertia: 1, speed: 1}, J2: {inertia: 2}, J3: {inertia: 1}, J4: {inertia: 1}}
  stops:
    s: {between: [J1, J2], upper: 0.5, restitution: 0.5}
  dampers:
    d: {between: [J2, J3], damping: 10}
  clutches:
    c: {between: [J3, J4], kinetic: 0.5, static: 1.0}
"""
    run = pwsys.simulate(pwsys.loads(text, "collide_damped.yaml"), 0.52,
                         t_out=[0.0, 0.5, 0.52])
    assert run.status == "completed", run.message
    hit = run.transitions[0]
    assert hit.name == "s impact, c stuck->forward" and hit.t == pytest.approx(0.5, abs=1e-12)
    after = dict(zip(run.state_names, hit.state_after, strict=True))
    assert abs(after["s_w_rel"] + 0.5) <= 1e-12 and abs(after["c_w_rel"]) <= 1e-12
    # Just after: the slip grows at 4.5 - 0.5 rad/s^2 less what the damper's decay takes.
    slip = run.x[-1, run.state_names.index("c_w_rel")]
    assert 0 < slip < 4.0 * 0.02


def test_modes_named_before_a_run_reaches_them_are_generated_on_demand() -> None:
    """A composed model loaded afresh knows its initial combination only; naming another
    (a run's start, a locked mode for boundaries) generates it, and a regime map labels
    the combinations its sweeps generated."""
    text = (MODELS / "driveline_backlash.yaml").read_text()
    fresh = lambda: pwsys.loads(text, f"geared_{id(object())}.yaml")  # noqa: E731
    run = pwsys.simulate(fresh(), 0.2, mode="backward__contact_neg")
    assert run.status == "completed"
    assert run.transitions[0].source == "backward__contact_neg" and run.transitions[0].t == 0
    with pytest.raises(pwsys.SimulationError, match="no periodic steady state"):
        pwsys.boundaries(fresh(), "f", 1.0, 30.0, mode="stuck__free")
    found = pwsys.regimes(fresh(), "f", [7.0], "Tp", [250.0], starts=0, n_max=2)
    assert "stuck__contact_neg" in found.regimes[0].label
    # A clutch starting stuck at a parameter's initial slip: refused where it is not.
    net = (MODELS / "driveline_network.yaml").read_text().replace(
        "f:   {value: 7,", "w0:  {value: 0, unit: rad/s}\n  f:   {value: 7,").replace(
        "state: {K_phi_rel: Tm/K}", "state: {K_phi_rel: Tm/K, tcc_w_rel: w0}")
    model = pwsys.loads(net, "network_w0.yaml")
    assert pwsys.simulate(model, 0.1).status == "completed"
    with pytest.raises(pwsys.ParameterError, match="starts in mode 'stuck'"):
        pwsys.simulate(model, 0.1, params={"w0": 1.0})


def test_simulate_with_a_solver_choice_runs_a_composed_model(capsys) -> None:
    """``--method`` chooses the solver of smoothed modes; a composed (linear) model runs
    as loaded and generates its combinations as before."""
    from helpers import run_cli

    rc, _, err = run_cli(capsys, "simulate", "coupled_clutches", "--t-end", "1.5",
                         "--method", "RK45")
    assert rc == 0, err
    assert "9 transitions" in err
