"""Newton on a fixed transition sequence (pwsys.analysis.sequence).

The solver's root is checked against what it did not compute: a plain
simulation from the root (the engine's own event search) must come back to
the root after one period with the same transitions at the same times, and
the orbit must be the compiled kernel's (a separate implementation of event
location and shooting).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pwsys
from pwsys.analysis.periodic import event_phases, forcing_period, steady_state
from pwsys.analysis.sequence import rules_of, solve_sequence

ROOT = Path(__file__).resolve().parents[1]
DRIVELINE = pwsys.load(ROOT / "models" / "driveline.yaml")

# (model, parameter, value of the guess orbit, value solved for)
CASES = [
    ("driveline", "f", 11.0, 11.3),  # stick-slip, 2 transitions
    ("driveline", "f", 7.0, 7.2),  # stick-slip, 6 transitions
    ("driveline", "f", 2.4, 2.5),  # low frequency: long slip phases
    ("bilinear", "f", 8.0, 8.3),
    ("ferri_heck", "omega", 1.0, 1.03),
    ("hartung", "omega", 1.3, 1.33),
    ("clearance", "omega", 0.5, 0.52),  # backlash: free flight and contact
]


def _solve(hm, orbit):
    m = hm.mode_index(orbit.mode0)
    rules = rules_of(hm, m, orbit.transitions)
    assert rules is not None
    T = forcing_period(hm)
    times = hm.t0 + np.array(event_phases(orbit)) * T
    return solve_sequence(hm, orbit.x0, m, rules, times, hm.t0, T, T / 64, hm.cyclic), m, T


@pytest.mark.parametrize("name, par, v0, v1", CASES)
def test_root_is_a_periodic_orbit_of_the_engine(name: str, par: str, v0: float,
                                                v1: float) -> None:
    model = pwsys.load(ROOT / "models" / f"{name}.yaml")
    prev = steady_state(model.instantiate({par: v0}), engine="compiled")
    assert prev.converged and prev.transitions
    hm = model.instantiate({par: v1})
    root, m, T = _solve(hm, prev)
    assert root is not None
    x, times = root
    # The engine, with its own event search, from the root over one period.
    run = pwsys.simulate(hm, hm.t0 + T, t0=hm.t0, x0=x, mode=m, t_out=np.array([hm.t0 + T]))
    assert run.completed and run.final_mode == m
    assert [tr.name for tr in run.transitions] == [tr.name for tr in prev.transitions]
    assert np.max(np.abs(np.array([tr.t for tr in run.transitions]) - times)) <= 1e-11
    act = ~hm.cyclic
    assert np.max(np.abs(run.final_state[act] - x[act])) <= 1e-10 * (1 + np.abs(x).max())
    # ... and it is the orbit the compiled kernel finds by its own shooting.
    ref = steady_state(hm, engine="compiled")
    assert ref.converged and len(ref.transitions) == len(prev.transitions)
    assert np.allclose(x[act], ref.x0[act], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name, par, v0, v1", CASES)
def test_next_sweep_point_needs_one_period_map(name: str, par: str, v0: float,
                                               v1: float) -> None:
    model = pwsys.load(ROOT / "models" / f"{name}.yaml")
    prev = steady_state(model.instantiate({par: v0}), engine="numpy")
    orbit = steady_state(model.instantiate({par: v1}), guess=prev, engine="numpy")
    assert orbit.converged and orbit.iterations == 1 and orbit.residual <= 1e-11
    ref = steady_state(model.instantiate({par: v1}), engine="compiled")
    assert [tr.name for tr in orbit.transitions] == [tr.name for tr in ref.transitions]
    for a, b in zip(orbit.transitions, ref.transitions, strict=True):
        assert abs(a.t - b.t) <= 1e-10
    cyclic = {s for s, c in zip(orbit.state_names, model.instantiate({par: v1}).cyclic,
                                strict=True) if c}  # their level is arbitrary
    for key, stats in orbit.outputs.items():
        if key in cyclic:
            continue
        r = ref.outputs[key]
        size = 1 + max(abs(r.max), abs(r.min))
        for stat in ("max", "min", "mean", "rms"):
            assert abs(getattr(stats, stat) - getattr(r, stat)) <= 1e-9 * size, (key, stat)


def test_changed_structure_is_not_forced() -> None:
    """A stick-slip structure offered where the orbit is pure stick (and the reverse):
    the search still ends on the orbit found from rest."""
    slip = steady_state(DRIVELINE.instantiate({"f": 14.0}), engine="numpy")
    stick = steady_state(DRIVELINE.instantiate({"f": 25.0}), engine="numpy")
    assert slip.transitions and not stick.transitions
    for guess, f in ((slip, 25.0), (stick, 14.0)):
        orbit = steady_state(DRIVELINE.instantiate({"f": f}), guess=guess, engine="numpy")
        cold = steady_state(DRIVELINE.instantiate({"f": f}), engine="compiled")
        assert orbit.converged and len(orbit.transitions) == len(cold.transitions)
        assert orbit.outputs["delta2"].max == pytest.approx(cold.outputs["delta2"].max,
                                                            rel=1e-9)


def test_sequences_it_cannot_fix_are_refused() -> None:
    hm = DRIVELINE.instantiate({"f": 7.0})
    orbit = steady_state(hm, engine="numpy")
    m = hm.mode_index(orbit.mode0)
    trs = list(orbit.transitions)
    assert rules_of(hm, m, trs) is not None
    assert rules_of(hm, m, trs[:-1]) is None  # does not come back to the start mode
    assert rules_of(hm, m, [replace(trs[0], immediate=True)] + trs[1:]) is None
    assert rules_of(hm, m, [replace(trs[0], name="nowhere")] + trs[1:]) is None
    # Event times out of order: no root is claimed.
    rules = rules_of(hm, m, trs)
    T = forcing_period(hm)
    times = hm.t0 + np.array(event_phases(orbit))[::-1] * T
    assert solve_sequence(hm, orbit.x0, m, rules, times, hm.t0, T, T / 64, hm.cyclic) is None


@settings(max_examples=12, deadline=None, derandomize=True)
@given(f=st.floats(6.0, 13.0), step=st.floats(-0.3, 0.3))
def test_continuation_lands_on_the_compiled_orbit(f: float, step: float) -> None:
    """From any nearby stick-slip orbit, the numpy path's start (the fixed-sequence
    solve, then the confirming map) gives the orbit the compiled kernel finds from rest."""
    prev = steady_state(DRIVELINE.instantiate({"f": f}), engine="numpy")
    orbit = steady_state(DRIVELINE.instantiate({"f": f + step}), guess=prev, engine="numpy")
    ref = steady_state(DRIVELINE.instantiate({"f": f + step}), engine="compiled")
    assert orbit.converged and ref.converged
    assert [tr.name for tr in orbit.transitions] == [tr.name for tr in ref.transitions]
    assert orbit.outputs["delta2"].max == pytest.approx(ref.outputs["delta2"].max, rel=1e-9)


@pytest.mark.parametrize("omega", [0.313, 0.426, 0.709, 0.935, 0.991])
def test_a_jump_never_settles_on_an_unstable_orbit(omega: float) -> None:
    """The backlash oscillator has coexisting orbits. From rest, the warm-up's last period
    (or a map's) may show the structure of an unstable period-1 orbit, which the
    fixed-sequence solve lands on exactly; such an orbit is not taken, and the search
    runs again without jumps: the result is the compiled kernel's (which makes none)."""
    model = pwsys.load(ROOT / "models" / "clearance.yaml")
    hm = model.instantiate({"omega": omega})
    a = steady_state(hm, engine="numpy")
    b = steady_state(hm, engine="compiled")
    assert (a.method, a.periods, a.stable) == (b.method, b.periods, b.stable)
    if a.converged:
        assert [tr.name for tr in a.transitions] == [tr.name for tr in b.transitions]
        assert a.outputs["x"].max == pytest.approx(b.outputs["x"].max, rel=1e-9)
