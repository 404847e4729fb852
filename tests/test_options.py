"""``SimOptions`` bounds are honoured by ``simulate`` and ``steady_state``.

For ``simulate`` a bound stops the run with a status and a message that says
which bound and where, and everything up to the stop is kept: the transitions
are the first ones of the unbounded run (bit for bit), the samples up to the
stop equal the unbounded run's, the final state is where the run stopped. For
``steady_state`` (whose period maps run under the same options) a bound that
stops a period map is a ``SimulationError`` saying so.

The Zeno settings are checked on a relay with a hysteresis band of 2e-11:
after t = 1 it switches every 2e-11 s at a constant rate (so the geometric
accumulation rule, which needs shrinking gaps, never applies): Zeno behaviour
is reported after exactly ``zeno_events`` transitions when they fall within
``zeno_window``, and not at all when the window is smaller than their span.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import load_model
from test_zeno import RELAY

import pwsys

FAST_RELAY = """
model: fast_relay
parameters: {eps: 1.0e-11, w: 1.0}
states: {x: }
inputs: {s: sin(w*t)}
modes:
  down:
    flow: {x: -1}
    transitions: [{to: up, guard: x + eps, direction: falling}]
  up:
    flow: {x: 1}
    transitions: [{to: down, guard: x - eps, direction: rising}]
initial: {mode: down, state: {x: 1}}
"""

# An undamped oscillator switching mode at every zero crossing: 6000 transitions in one
# period of its slow forcing (more than the kernel records per call, so the wall clock
# is read during a period map).
BUZZ = """
model: buzz
parameters: {w: 0.01, k: 900}
states: {x: , v: }
inputs: {u: sin(w*t)}
flow: {x: v, v: u - k*x}
modes:
  a: {transitions: [{to: b, guard: x, direction: rising}]}
  b: {transitions: [{to: a, guard: x, direction: falling}]}
initial: {mode: a, state: {x: 1}}
"""

FORCED_RELAY = RELAY.replace("parameters: {k: 1.0}", "parameters: {k: 1.0}\ninputs: {s: sin(t)}")


@pytest.fixture(scope="module")
def full_run() -> pwsys.Trajectory:
    run = pwsys.simulate(load_model("driveline"), 200.0, dt_out=0.01)
    assert run.completed and len(run.transitions) > 5000
    return run


def assert_prefix(stopped: pwsys.Trajectory, full: pwsys.Trajectory) -> None:
    """Everything the stopped run kept is the unbounded run's, up to where it stopped."""
    k = len(stopped.transitions)
    assert k < len(full.transitions)
    for a, b in zip(stopped.transitions, full.transitions[:k], strict=True):
        assert (a.t, a.source, a.target) == (b.t, b.source, b.target)
        np.testing.assert_array_equal(a.state_after, b.state_after)
    assert stopped.final_time >= stopped.transitions[-1].t
    assert len(stopped.t) == np.searchsorted(full.t, stopped.final_time, side="right")
    np.testing.assert_array_equal(stopped.t, full.t[:len(stopped.t)])
    np.testing.assert_allclose(stopped.x, full.x[:len(stopped.t)], rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(stopped.mode, full.mode[:len(stopped.t)])


def test_max_events_stops_simulate_and_keeps_the_run(full_run) -> None:
    run = pwsys.simulate(load_model("driveline"), 200.0, dt_out=0.01,
                         options=pwsys.SimOptions(max_events=7))
    assert run.status == "max_events" and not run.completed
    assert "max_events=7" in run.message and f"t={run.final_time:.12g}" in run.message
    assert len(run.transitions) == 7
    assert_prefix(run, full_run)
    last = run.transitions[-1]
    assert run.final_time == last.t
    np.testing.assert_array_equal(run.final_state, last.state_after)
    assert run.mode_names[run.final_mode] == last.target


def test_max_wall_stops_simulate_and_keeps_the_run(full_run) -> None:
    run = pwsys.simulate(load_model("driveline"), 200.0, dt_out=0.01,
                         options=pwsys.SimOptions(max_wall=1e-6))
    assert run.status == "timeout"
    assert "wall-clock" in run.message and "max_wall" in run.message
    assert 0 < run.final_time < 200.0 and run.transitions
    assert_prefix(run, full_run)
    mode, x = run.final_mode, run.final_state
    # The run goes on from where it stopped, to the unbounded run's end.
    rest = pwsys.simulate(load_model("driveline"), 200.0, t0=run.final_time, x0=x, mode=mode,
                          t_out=np.array([200.0]))
    assert rest.completed
    assert len(run.transitions) + len(rest.transitions) == len(full_run.transitions)
    assert abs(rest.final_state[2] - full_run.final_state[2]) <= 1e-9


def test_no_wall_bound() -> None:
    run = pwsys.simulate(pwsys.loads(BUZZ), 700.0, t_out=np.array([700.0]),
                         options=pwsys.SimOptions(max_wall=None))
    assert run.completed and len(run.transitions) > 4096


def test_max_events_and_max_wall_stop_steady_state() -> None:
    with pytest.raises(pwsys.SimulationError, match="max_events=3"):
        pwsys.steady_state(load_model("driveline"), options=pwsys.SimOptions(max_events=3))
    with pytest.raises(pwsys.SimulationError, match="wall-clock bound"):
        pwsys.steady_state(pwsys.loads(BUZZ), options=pwsys.SimOptions(max_wall=1e-3))
    # Without the bounds the same maps run (one period of BUZZ: 6000 transitions).
    run = pwsys.simulate(pwsys.loads(BUZZ), 2 * np.pi / 0.01, t_out=[2 * np.pi / 0.01])
    assert run.completed and len(run.transitions) == 6001


@pytest.mark.parametrize(("options", "status", "count"), [
    (pwsys.SimOptions(), "zeno", 20),
    (pwsys.SimOptions(zeno_events=5), "zeno", 5),
    (pwsys.SimOptions(zeno_events=100), "zeno", 100),
    (pwsys.SimOptions(zeno_events=1000, zeno_window=1e-6), "zeno", 1000),
    (pwsys.SimOptions(zeno_window=1e-11, max_events=1000), "max_events", 1000),
])
def test_zeno_settings_are_honoured_by_simulate(options, status, count) -> None:
    run = pwsys.simulate(pwsys.loads(FAST_RELAY), 3.0, options=options)
    assert run.status == status and len(run.transitions) == count, run.message
    te = run.event_times
    assert te[0] == pytest.approx(1.0 + 1e-11, abs=1e-15)
    assert np.allclose(np.diff(te), 2e-11, rtol=1e-3)
    if status == "zeno":
        assert f"last {count} within" in run.message and "down" in run.message
        assert "'x + eps'" in run.message and "'x - eps'" in run.message
    assert run.final_time == te[-1] and run.t[-1] <= run.final_time


def test_zeno_settings_are_honoured_by_steady_state() -> None:
    model = pwsys.loads(FAST_RELAY)
    with pytest.raises(pwsys.SimulationError, match="Zeno behaviour.*last 20 within"):
        pwsys.steady_state(model)
    with pytest.raises(pwsys.SimulationError, match="Zeno behaviour.*last 7 within"):
        pwsys.steady_state(model, options=pwsys.SimOptions(zeno_events=7))
    with pytest.raises(pwsys.SimulationError, match="max_events=500"):
        pwsys.steady_state(model, options=pwsys.SimOptions(zeno_window=1e-11, max_events=500))


def test_max_iterations_is_honoured() -> None:
    run = pwsys.simulate(pwsys.loads(RELAY), 3.0, options=pwsys.SimOptions(max_iterations=5))
    assert run.status == "event_loop" and "more than 5 transitions at one instant" in run.message
    assert len(run.transitions) <= 7 and run.final_time == 1.0
    with pytest.raises(pwsys.SimulationError, match="event loop at t=1"):
        pwsys.steady_state(pwsys.loads(FORCED_RELAY), options=pwsys.SimOptions(max_iterations=4))


def test_h_max_changes_nothing_but_the_step(full_run) -> None:
    """A smaller search step finds the same events at the same times (the flow is exact)."""
    run = pwsys.simulate(load_model("driveline"), 2.0, dt_out=0.01,
                         options=pwsys.SimOptions(h_max=1e-4))
    k = len(run.transitions)
    assert k > 50
    ref = full_run.event_times[:k]
    assert np.max(np.abs(run.event_times - ref)) <= 1e-12
    assert [t.target for t in run.transitions] == [t.target for t in full_run.transitions[:k]]


@pytest.mark.parametrize("kwargs", [{"max_events": 0}, {"max_events": 2.5},
                                    {"max_iterations": 0}, {"zeno_events": 4},
                                    {"zeno_window": 0.0}, {"h_max": -1.0},
                                    {"max_wall": 0.0}])
def test_bad_options_are_refused(kwargs) -> None:
    with pytest.raises(ValueError):
        pwsys.SimOptions(**kwargs)
