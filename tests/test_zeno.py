"""Zeno behaviour, chattering and event loops are detected and reported, never looped on.

Reference results: the bouncing ball with restitution e accumulates impacts at
t* = t1 + 2 e v1 / (g (1 - e)) with t1 = sqrt(2 h / g), v1 = g t1 (closed form
of the geometric series of flight times).
"""

from __future__ import annotations

import math
import re

import pytest
from helpers import load_model

import pwsys

BALL = """
model: bouncing_ball
parameters: {g: 9.81, e: 0.5, h0: 1.0}
states: {x: {unit: m}, v: {unit: m/s}}
flow: {x: v, v: -g}
modes:
  fly:
    transitions:
      - {to: fly, guard: x, direction: falling, reset: {v: -e*v}}
initial: {mode: fly, state: {x: h0}}
"""

RELAY = """
model: relay
parameters: {k: 1.0}
states: {x: }
modes:
  down:
    flow: {x: -k}
    transitions: [{to: up, guard: x, direction: falling}]
  up:
    flow: {x: k}
    transitions: [{to: down, guard: x, direction: rising}]
initial: {mode: down, state: {x: 1}}
"""

# A stick mode entered and left at the same instant forever: the slip flow has
# the wrong sign and the run starts exactly at breakaway, so stick's guard points
# out, the slip speed turns negative at once and slip's guard points out again.
STICK_LOOP = """
model: stick_loop
parameters: {F: 1.0}
states: {x: , v: }
inputs: {P: F + sin(t)}
modes:
  stick:
    flow: {x: 0, v: 0}
    transitions:
      - {to: slip, guard: P - F, direction: rising}
  slip:
    flow: {x: v, v: F - P}
    transitions:
      - {to: stick, guard: v, direction: falling, reset: {v: 0}}
initial: {mode: stick}
"""


def test_bouncing_ball_zeno_time() -> None:
    model = pwsys.loads(BALL)
    run = pwsys.simulate(model, 5.0)
    assert run.status == "zeno"
    g, e, h0 = 9.81, 0.5, 1.0
    t1 = math.sqrt(2 * h0 / g)
    t_star = t1 + 2 * e * g * t1 / (g * (1 - e))
    assert abs(run.transitions[0].t - t1) < 1e-12
    # The first bounces follow the closed form exactly.
    t_k, v_k = t1, g * t1
    for tr in run.transitions[:20]:
        assert abs(tr.t - t_k) < 1e-11 * max(1, t_k)
        v_k *= e
        t_k += 2 * v_k / g
    assert run.transitions[-1].t < t_star
    assert abs(_limit(run.message) - t_star) < 1e-9
    assert "Zeno" in run.message and "fly" in run.message and "'x'" in run.message
    # Nothing is lost: samples up to the last transition are kept.
    assert run.t[-1] <= run.final_time and run.t[-1] > 0.9 * t_star


def _limit(message: str) -> float:
    match = re.search(r"accumulate at t=([0-9.eE+-]+)", message)
    assert match, message
    return float(match.group(1))


def test_relay_chattering_is_an_event_loop() -> None:
    run = pwsys.simulate(pwsys.loads(RELAY), 3.0)
    assert run.status == "event_loop"
    assert abs(run.transitions[0].t - 1.0) < 1e-12
    assert "t=1" in run.message
    assert "down" in run.message and "up" in run.message
    assert len(run.transitions) <= 40


def test_stick_entered_and_left_at_once_is_reported() -> None:
    run = pwsys.simulate(pwsys.loads(STICK_LOOP), 10.0)
    assert run.status == "event_loop"
    assert run.transitions[0].t == 0.0
    assert "t=0" in run.message and "stick" in run.message and "slip" in run.message


@pytest.mark.parametrize("e", [0.3, 0.8])
def test_zeno_is_found_for_several_restitutions(e: float) -> None:
    model = pwsys.loads(BALL)
    run = pwsys.simulate(model, 20.0, params={"e": e})
    assert run.status == "zeno"
    g, t1 = 9.81, math.sqrt(2 / 9.81)
    t_star = t1 + 2 * e * g * t1 / (g * (1 - e))
    assert abs(_limit(run.message) - t_star) < 1e-7 * t_star


BALL_AT_REST = """
model: bouncing_ball_rests
description: the physics of the Zeno limit written in the model - a slow impact ends at rest
parameters: {g: 9.81, e: 0.5, h0: 1.0, v_rest: 1.0e-3}
states: {x: , v: }
modes:
  fly:
    flow: {x: v, v: -g}
    transitions:
      - {to: rest, guard: x, direction: falling, condition: v > -v_rest, reset: {x: 0, v: 0},
         priority: 1}
      - {to: fly, guard: x, direction: falling, reset: {x: 0, v: -e*v}, priority: 2}
  rest:
    terminal: true
    flow: {x: 0, v: 0}
initial: {mode: fly, state: {x: h0}}
"""


def test_ball_comes_to_rest_when_the_model_says_how() -> None:
    run = pwsys.simulate(pwsys.loads(BALL_AT_REST), 5.0)
    assert run.completed
    assert run.transitions[-1].target == "rest"
    g, e = 9.81, 0.5
    t1 = math.sqrt(2 / g)
    v1 = g * t1
    bounces = math.ceil(math.log(1e-3 / v1) / math.log(e))  # impacts faster than v_rest
    assert len(run.transitions) == bounces + 1
    t_star = t1 + 2 * e * v1 / (g * (1 - e))
    assert run.transitions[-1].t < t_star
    assert run.final_state.tolist() == [0.0, 0.0]


def test_grazing_stop_is_not_an_event_loop() -> None:
    """A slip ending exactly as Gamma reaches Tsf (found by the validation sweep): the
    clutch stops for zero time and slips on, instead of cycling slip -> stick -> slip."""
    model = load_model("driveline")
    run = pwsys.simulate(model, 26.0, params={"f": 7, "I2": "0.2*I1"}, dt_out=0.01)
    assert run.completed, run.message
    same = [(a, b) for a, b in zip(run.transitions, run.transitions[1:], strict=False)
            if a.t == b.t]
    assert all(a.source == b.target and a.target == b.source for a, b in same)
