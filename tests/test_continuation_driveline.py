"""The driveline of Duan & Singh (Table 1) continued in the forcing frequency.

The linear theory of ``pwsys boundaries`` (Fig 5) gives where the pure-stick orbit
starts to slip: continuation must find those edges as grazing points of the stick
guard ``Gamma - Tsf``, to 1e-6 Hz. Every change of the transition sequence that
continuation reports in between is confirmed by steady states computed on their
own (from rest, by shooting and integration) 1e-4 Hz on either side: different
sequences, each the branch's.
"""

from pathlib import Path

import numpy as np
import pytest
import reference as ref
from helpers import unreported_bifurcations
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import pwsys

DRIVELINE = Path(__file__).resolve().parents[1] / "models" / "driveline.yaml"


@pytest.fixture(scope="module")
def model():
    return pwsys.load(DRIVELINE)


@pytest.fixture(scope="module")
def edges(model):
    return pwsys.boundaries(model, "f", 1.0, 40.0).intervals


def _changes(result):
    return [s for s in result.special_points if s.type in ("grazing", "vanishing_segment")]


def _sequence(orbit) -> tuple:
    return pwsys.analysis.continuation.canonical(orbit.sequence)


@pytest.mark.parametrize("lo, hi, edge", [(1.5, 3.5, 0), (14.0, 15.0, 1)])
def test_grazing_at_the_linear_theory_edges_and_every_change_confirmed(model, edges, lo, hi,
                                                                       edge):
    (interval,) = edges
    result = pwsys.continuation(model, "f", lo, hi)
    changes = _changes(result)
    assert changes, "no change of the transition sequence found"
    nearest = min(changes, key=lambda s: abs(s.value - interval[edge]))
    assert nearest.type == "grazing" and nearest.detail == "stick: Gamma - Tsf"
    assert abs(nearest.value - interval[edge]) <= 1e-6
    for s in changes:
        below = pwsys.steady_state(model, params={"f": s.value - 1e-4})
        above = pwsys.steady_state(model, params={"f": s.value + 1e-4})
        assert below.converged and above.converged
        assert _sequence(below) != _sequence(above), f"no change at f = {s.value}"
    # The branch's own orbits next to each change have the same two sequences.
    points = result.branches[0].points
    for s in changes:
        before = points[s.index - 1]
        after = points[s.index]
        b = pwsys.steady_state(model, params={"f": before.value})
        a = pwsys.steady_state(model, params={"f": after.value})
        assert _sequence(b) == pwsys.analysis.continuation.canonical(tuple(before.sequence))
        assert _sequence(a) == pwsys.analysis.continuation.canonical(tuple(after.sequence))


def test_the_grazing_curve_of_the_stick_orbit_is_the_linear_theory_boundary(model):
    """In (f, Tsf) the onset of slip from pure stick moves fast (1.97 Hz at Tsf = 350 N m,
    1.34 Hz at 346): tracked, it stays on the linear-theory edge of Fig 5."""
    result = pwsys.track(model, "grazing", "f", 1.0, 2.5, "Tsf", [350.0, 348.0])
    (curve,) = [c for c in result.curves if c.detail == "stick: Gamma - Tsf"]
    assert len(curve.points) >= 2
    for sp, tsf in zip(curve.points, curve.q, strict=True):
        edge = pwsys.boundaries(model, "f", 0.5, 40.0, params={"Tsf": tsf}).intervals[0][0]
        assert abs(sp.value - edge) <= 1e-6


def test_no_turn_where_the_section_moves(model):
    """Between 5 and 9 Hz transitions reach the section and the section moves: the branch,
    which has no fold here, must go on to larger f (it once turned back near 7.8 Hz)."""
    result = pwsys.continuation(model, "f", 5.0, 9.0)
    values = [p.value for p in result.branches[0].points]
    assert all(b > a for a, b in zip(values, values[1:], strict=False))
    assert values[-1] == pytest.approx(9.0)


def test_no_jump_to_another_part_of_the_branch(model):
    """With C = 2 N m s/rad, Newton once converged from a step at 8.9 Hz to the same
    branch at 4.8 Hz, far along the arclength hyperplane; such a point is refused and the
    step shortened, so the branch, which has no fold, grows in f all the way."""
    result = pwsys.continuation(model, "f", 1.0, 40.0, params={"C": 2.0})
    values = [p.value for p in result.branches[0].points]
    assert all(b > a for a, b in zip(values, values[1:], strict=False))
    assert values[-1] == pytest.approx(40.0)


@pytest.mark.slow
@settings(max_examples=8)
@given(f0=st.floats(2.0, 30.0), Tp=st.floats(150.0, 400.0), Tm=st.floats(50.0, 150.0),
       C=st.floats(0.5, 3.0), I2=st.floats(0.01, 0.04))
def test_branch_points_on_random_drivelines_are_the_reference_orbits(model, f0, Tp, Tm, C,
                                                                     I2):
    """On random drivelines near Table 1, the points of a branch (its start, middle and
    end) are periodic orbits of the paper's equations integrated by scipy
    (``reference.driveline``, written without pwsys) over one period from the start,
    phase and mode each reports, and every doubling or fold its points show is
    reported."""
    params = {"Tp": Tp, "Tm": Tm, "C": C, "I2": I2}
    result = pwsys.continuation(model, "f", f0, f0 + 1.5, params=params, max_points=25)
    assert unreported_bifurcations(result) == []
    pts = result.branches[0].points
    checked = 0
    for q in (pts[0], pts[len(pts) // 2], pts[-1]):
        p = model.numeric({**params, "f": q.value}).parameter_values()
        run = ref.driveline(p).run(q.t0, q.t0 + q.period, q.x0, q.mode0)
        if not run.min_guard_margin() > 1e-6:
            continue  # (the reference cannot follow an orbit that grazes a guard)
        checked += 1
        x0 = np.array(q.x0)
        scale = np.array([1.0, 1.0, p["Tp"] / p["K"], 10.0]) + np.abs(x0)
        periodic = ~model.structure.cyclic  # (delta1, the clutch's slip angle, may drift)
        assert run.final_mode == q.mode0
        gap = np.abs(run.final_state - x0)[periodic]
        assert np.all(gap <= 1e-7 * scale[periodic]), (q.value, run.final_state, x0)
    assume(checked)


def test_two_changes_of_sequence_within_one_step_are_both_located():
    """Between f = 2.6381 and 2.6397 the backlash driveline's orbit has four transitions
    (the clutch stays stuck), six on either side (a slip; a second contact). One step of
    the branch over 2.5-2.8 Hz crosses the whole stretch: both changes are located, and
    steady states found on their own between and beyond them have the three sequences."""
    model = pwsys.load(DRIVELINE.parent / "driveline_backlash.yaml")
    result = pwsys.continuation(model, "f", 2.5, 2.8)
    changes = sorted(s.value for s in _changes(result) if 2.63 < s.value < 2.645)
    assert len(changes) == 2, [(s.type, s.value) for s in _changes(result)]
    pts = result.branches[0].points
    sequences = []
    for v in (changes[0] - 2e-4, sum(changes) / 2, changes[1] + 2e-4):
        q = min(pts, key=lambda p: abs(p.value - v))
        orbit = pwsys.steady_state(model, params={"f": v}, n_max=1, guess=pwsys.OrbitGuess(
            x0=np.array(q.x0), mode0=q.mode0, periods=q.periods))
        assert orbit.converged and orbit.stable
        sequences.append(_sequence(orbit))
    assert [len(s) for s in sequences] == [6, 4, 6]
    assert sequences[0] != sequences[2]
