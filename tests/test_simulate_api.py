"""``pwsys.simulate``: its arguments, what a Trajectory holds, and observers.

* initial state, mode (by name or index) and time; the default sample grid;
  bad arguments are ``ValueError`` / ``KeyError`` with a message;
* a sample at an event time belongs to the mode entered there; samples at the
  end take the final state; the transitions carry their guard, direction,
  condition and the state before and after the reset;
* an :class:`pwsys.Observer` sees the run as it happens: one ``on_start``, the
  samples segment by segment (together exactly the trajectory's), every
  transition in order, progress up to ``t_end``, one ``on_end``.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import load_model
from test_flow import RESONANCE

import pwsys


def driveline() -> pwsys.CompiledModel:
    return load_model("driveline")


def test_initial_state_mode_and_time() -> None:
    x0 = [0.1, 50.0, 0.3, 2.0]
    a = pwsys.simulate(driveline(), 1.3, x0=x0, mode="slip_pos", t0=1.0, dt_out=0.01)
    b = pwsys.simulate(driveline(), 1.3, x0=np.array(x0), mode=1, t0=1.0, dt_out=0.01)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.t[0] == 1.0 and a.t[-1] == 1.3 and len(a.t) == 31
    np.testing.assert_array_equal(a.x[0], x0)
    assert a.mode_names[a.mode[0]] == "slip_pos"
    default = pwsys.simulate(driveline(), 2.0)
    assert len(default.t) == 1001 and default.t[-1] == 2.0  # (t_end - t0) / 1000
    np.testing.assert_array_equal(default.x[0], driveline().numeric().x0[0])
    assert default.parameters == driveline().defaults
    assert default.units["delta2"] == "rad" and default.units["Te"] == "N m"


@pytest.mark.parametrize(("kwargs", "error", "match"), [
    ({"x0": [0.0, 0.0, 0.0]}, ValueError, "x0 must have 4 entries"),
    ({"x0": [0.0, np.nan, 0.0, 0.0]}, ValueError, "finite"),
    ({"mode": "glide"}, KeyError, "no mode 'glide'"),
    ({"mode": 3}, KeyError, "no mode 3"),
    ({"t0": 2.0}, ValueError, "t_end"),
    ({"dt_out": 0.0}, ValueError, "dt_out must be positive"),
    ({"dt_out": 1e-9}, ValueError, "samples"),
    ({"params": {"f": -2.0}}, pwsys.ParameterError, "must be > 0"),
])
def test_bad_arguments(kwargs: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        pwsys.simulate(driveline(), 1.0, **kwargs)


def test_a_non_finite_end_time_is_refused() -> None:
    with pytest.raises(ValueError, match="t_end"):
        pwsys.simulate(driveline(), float("nan"))


def test_a_run_of_zero_length_is_its_initial_state() -> None:
    run = pwsys.simulate(pwsys.loads(RESONANCE), 0.0)
    assert run.completed and run.t.tolist() == [0.0]
    np.testing.assert_array_equal(run.x[0], [0.0, 0.0])


def test_samples_at_events_and_at_the_end() -> None:
    first = pwsys.simulate(driveline(), 0.3)
    te = first.event_times
    assert len(te) >= 4
    run = pwsys.simulate(driveline(), 0.3, t_out=np.r_[te[:4], 0.3])
    for k, tr in enumerate(first.transitions[:4]):
        assert run.mode_names[run.mode[k]] == tr.target  # an event time is the new mode's
        np.testing.assert_allclose(run.x[k], tr.state_after, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(run.x[-1], run.final_state, rtol=1e-14, atol=1e-14)
    assert run.final_time == 0.3 and run.mode[-1] == run.final_mode


def test_transition_records() -> None:
    run = pwsys.simulate(driveline(), 0.5)
    seen = set()
    for tr in run.transitions:
        assert tr.name == f"{tr.source}->{tr.target}"
        if tr.source == "stick":
            assert tr.direction == ("rising" if tr.target == "slip_pos" else "falling")
            assert tr.guard == ("Gamma - Tsf" if tr.target == "slip_pos" else "Gamma + Tsf")
            assert tr.condition is None and tr.condition_value is None
        else:
            assert tr.guard == "delta1_dot" and tr.condition in (
                "Gamma >= -Tsf", "Gamma < -Tsf", "Gamma <= Tsf", "Gamma > Tsf")
            assert tr.condition_value is True and tr.state_after[1] == 0.0
        assert not tr.immediate
        seen.add((tr.source, tr.target))
    assert len(seen) >= 4
    segs = run.segments
    assert segs[0].t0 == 0.0 and segs[-1].t1 == 0.5
    assert all(a.t1 == b.t0 for a, b in zip(segs, segs[1:], strict=False))
    assert [run.mode_names[s.mode] for s in segs[1:]] == [t.target for t in run.transitions]


class Recorder(pwsys.Observer):
    def __init__(self) -> None:
        self.calls: list[str] = []
        self.samples: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]] = []
        self.transitions: list[pwsys.Transition] = []
        self.progress: list[tuple[float, float]] = []
        self.start = self.end = None

    def on_start(self, model, t0, x0, mode) -> None:
        self.calls.append("start")
        self.start = (model.name, t0, x0.copy(), mode)

    def on_samples(self, mode, t, x, y) -> None:
        self.calls.append("samples")
        self.samples.append((mode, t.copy(), x.copy(), y.copy()))

    def on_transition(self, transition) -> None:
        self.calls.append("transition")
        self.transitions.append(transition)

    def on_progress(self, t, t_end) -> None:
        self.progress.append((t, t_end))

    def on_end(self, trajectory) -> None:
        self.calls.append("end")
        self.end = trajectory


@pytest.mark.parametrize("t_out", [None, "events"])
def test_an_observer_sees_the_whole_run(t_out) -> None:
    # 120 s: more transitions than the kernel records per call (the run comes in chunks)
    base = pwsys.simulate(driveline(), 120.0, dt_out=1e-2)
    times = None if t_out is None else np.r_[0.0, base.event_times[::7], 120.0]
    obs = Recorder()
    run = pwsys.simulate(driveline(), 120.0, dt_out=1e-2, t_out=times, observer=obs)
    assert obs.calls[0] == "start" and obs.calls[-1] == "end"
    assert obs.calls.count("start") == obs.calls.count("end") == 1
    assert obs.start[0] == "driveline" and obs.start[1] == 0.0 and obs.start[3] == "stick"
    assert obs.end is run
    assert [(a.t, a.name) for a in obs.transitions] == [(b.t, b.name) for b in run.transitions]
    assert len(obs.transitions) == len(base.transitions) > 4096
    t = np.concatenate([s[1] for s in obs.samples])
    x = np.concatenate([s[2] for s in obs.samples])
    y = np.concatenate([s[3] for s in obs.samples])
    np.testing.assert_array_equal(t, run.t)
    np.testing.assert_array_equal(x, run.x)
    np.testing.assert_array_equal(y, run.y)
    modes = np.concatenate([[s[0]] * len(s[1]) for s in obs.samples])
    assert modes.tolist() == run.mode_name_at_samples()
    progress = [p for p, _ in obs.progress]
    assert progress == sorted(progress) and progress[-1] == 120.0 and len(progress) > 1
    assert {e for _, e in obs.progress} == {120.0}
    # Samples come before the transition that ends their segment.
    k = obs.calls.index("transition")
    assert "samples" in obs.calls[:k]


def test_an_observer_of_a_stopped_run() -> None:
    obs = Recorder()
    run = pwsys.simulate(driveline(), 5.0, dt_out=1e-3, observer=obs,
                         options=pwsys.SimOptions(max_events=5))
    assert run.status == "max_events" and obs.end is run and len(obs.transitions) == 5
    np.testing.assert_array_equal(np.concatenate([s[1] for s in obs.samples]), run.t)


def test_an_observer_of_a_smoothed_run() -> None:
    obs = Recorder()
    run = pwsys.simulate(load_model("driveline_smooth").numeric().with_solver(method="LSODA"),
                         0.05, dt_out=1e-3, observer=obs)
    assert obs.calls == ["start", "samples", "end"]
    np.testing.assert_array_equal(obs.samples[0][1], run.t)
    np.testing.assert_array_equal(obs.samples[0][2], run.x)
