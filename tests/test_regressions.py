"""Regressions: each test pins one defect found and fixed in the engine.

* a chain of two transitions at one instant (a reset lands on the next mode's
  guard): its saltation Jacobian equals central finite differences of runs;
* a scaled copy of the crossed guard (``2x - 1`` after ``x - 0.5``) does not fire
  again at the same instant;
* a diverging flow is reported (status ``diverged``), with every finite sample kept;
* the Jacobian of a run without transitions is ``expm(A t)`` (finite differences).
"""

from __future__ import annotations

import numpy as np

import pwsys

CHAIN = """
model: chain
description: a crossing whose reset lands on the next mode's guard, which fires at once
states: {x: , y: }
flow: {x: -1, y: 1}
modes:
  A:
    transitions: [{to: B, guard: x, direction: falling, reset: {y: 0}}]
  B:
    flow: {x: -1, y: 2}
    transitions: [{to: C, guard: y, direction: rising}]
  C:
    flow: {x: 1, y: 3}
    terminal: true
initial: {mode: A, state: {x: 1, y: 5}}
"""

SCALED = """
model: scaled
description: the same surface written as x - 1 in a and 2*x - 2 in b
states: {x: , v: }
flow: {x: v, v: -4*x}
modes:
  a:
    transitions: [{to: b, guard: x - 0.5, direction: falling}]
  b:
    transitions: [{to: a, guard: 2*x - 1, direction: falling}]
initial: {mode: a, state: {x: 1}}
"""

DIVERGES = """
model: diverges
states: {x: }
inputs: {u: sin(t)}
flow: {x: 50*x + u}
modes: {a: {terminal: true}}
initial: {mode: a, state: {x: 1}}
"""


def test_saltation_of_a_chain_at_one_instant_matches_finite_differences() -> None:
    hm = pwsys.loads(CHAIN).numeric()
    x0 = np.array([1.0, 5.0])
    run = pwsys.simulate(hm, 2.0, x0=x0, sensitivity=True)
    assert [tr.immediate for tr in run.transitions] == [False, True]
    fd = np.zeros((2, 2))
    for j in range(2):
        xp, xm = x0.copy(), x0.copy()
        xp[j] += 1e-6
        xm[j] -= 1e-6
        fd[:, j] = (pwsys.simulate(hm, 2.0, x0=xp).final_state
                    - pwsys.simulate(hm, 2.0, x0=xm).final_state) / 2e-6
    assert np.allclose(run.jacobian, fd, atol=1e-8)


def test_a_scaled_copy_of_the_crossed_guard_does_not_fire_again() -> None:
    run = pwsys.simulate(pwsys.loads(SCALED), 4.0)
    assert run.completed
    # x = cos 2t falls through 0.5 at pi/6 + k pi: one transition per crossing.
    assert np.allclose(run.event_times, np.pi / 6 + np.pi * np.arange(2), atol=1e-12)


def test_a_diverging_flow_is_reported_not_completed() -> None:
    with np.errstate(all="ignore"):
        run = pwsys.simulate(pwsys.loads(DIVERGES), 20.0)
    assert run.status == "diverged" and "not finite" in run.message
    # With a guard to watch, the search stops where the state leaves the floats,
    # and keeps every finite sample before that.
    guarded = DIVERGES.replace("{a: {terminal: true}}",
                               "{a: {transitions: [{to: a, guard: x + 1, direction: falling}]}}")
    with np.errstate(all="ignore"):
        run = pwsys.simulate(pwsys.loads(guarded), 20.0)
    assert run.status == "diverged" and run.final_time < 20.0
    assert len(run.t) > 0 and np.all(np.isfinite(run.x))


def test_jacobian_without_transitions_is_the_flow_exponential() -> None:
    model = pwsys.loads(SCALED.replace("guard: x - 0.5", "guard: x + 5"))
    run = pwsys.simulate(model, 1.3, x0=[0.5, 1.0], sensitivity=True)
    assert run.completed and not run.transitions
    w = 2.0  # x'' = -4 x
    c, s = np.cos(w * 1.3), np.sin(w * 1.3)
    np.testing.assert_allclose(run.jacobian, [[c, s / w], [-w * s, c]], rtol=0, atol=1e-13)
