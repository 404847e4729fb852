"""Folds and hysteresis of the backlash oscillator's bent-over resonance.

``models/clearance.yaml`` with ``F1 = 0.02`` (the other parameters at their
defaults: ``F0 = 0.1``, ``c = 0.05``, ``m = k = b = 1``): near resonance the drive
flank loses contact once a cycle (single-sided impacts; the back flank is never
reached), the mean stiffness drops and the period-1 response bends over to lower
frequencies. From omega = 0.5 to 1.4 it is one branch with two folds: stable from
0.5 up to the fold near 0.8994 (through the grazing point where contact starts to
be lost, 0.8973), unstable back down to the fold near 0.5331, stable again from
there up to 1.4 (through the grazing point near 1.0920 where contact is kept
again). Between the folds a stable orbit of small and one of large amplitude
coexist, so a slow sweep jumps up at the right fold and down at the left one.

The checks are exact: each fold is bracketed to 1e-8 in omega by Newton's method
(two orbits on one side, none on the other), and each sweep point is compared with
an orbit of the branch at the same parameter value (Newton from the sweep's orbit
at the value of a branch point reproduces that point), not with an interpolation.
"""

from pathlib import Path

import numpy as np
import pytest
from helpers import unreported_bifurcations

import pwsys

CLEARANCE = Path(__file__).resolve().parents[1] / "models" / "clearance.yaml"
PARAMS = {"F1": 0.02}
LO, HI = 0.5, 1.4
GRID = np.linspace(LO, HI, 91)  # step 0.01: 0.53 | 0.5331 | 0.54 and 0.89 | 0.8994 | 0.90
SAME = 1e-8  # relative difference of two computations of one orbit's max x


@pytest.fixture(scope="module")
def model():
    return pwsys.load(CLEARANCE)


@pytest.fixture(scope="module")
def result(model):
    return pwsys.continuation(model, "omega", LO, HI, params=PARAMS)


@pytest.fixture(scope="module")
def folds(result):
    """The two folds, left (upper branch ends: the jump down) and right (lower branch
    ends: the jump up)."""
    found = sorted((s for s in result.special_points if s.type == "fold"),
                   key=lambda s: s.value)
    assert len(found) == 2, [(s.type, s.value) for s in result.special_points]
    return found


@pytest.fixture(scope="module")
def parts(result, folds):
    """The branch's lower stable part, its unstable part and its upper stable part."""
    left, right = folds
    pts = result.branches[0].points
    return pts[:right.index], pts[right.index:left.index], pts[left.index:]


def _sweep(model, values):
    # One chunk: a sweep continues from point to point only within a chunk (32 values
    # by default) and starts each chunk again from the model's initial state, which
    # between the folds may lie in the other orbit's basin (the down-sweep would leave
    # the upper branch at omega = 0.76, the first value of its third chunk).
    return pwsys.sweep(model, "omega", values, params=PARAMS, chunk=len(values))


@pytest.fixture(scope="module")
def up(model):
    return _sweep(model, GRID)


@pytest.fixture(scope="module")
def down(model):
    return _sweep(model, GRID[::-1])


def _x_max(point):
    return point.outputs["x"]["max"]


def _phase0_guess(model, point):
    """A branch orbit's start moved to the model's initial forcing phase (t = 0 modulo
    the period), where ``OrbitGuess`` states are taken: continuation may have moved
    its section (``point.t0``) anywhere in the period."""
    period = 2 * np.pi / point.value
    run = pwsys.simulate(model, (np.floor(point.t0 / period) + 1) * period,
                         params={**PARAMS, "omega": point.value}, t0=point.t0,
                         x0=np.array(point.x0), mode=point.mode0)
    assert run.completed
    return pwsys.OrbitGuess(x0=np.array(run.final_state),
                            mode0=run.mode_names[run.final_mode], periods=1)


def test_one_branch_bends_over_through_both_folds(result, folds, parts):
    branch = result.branches[0]
    pts = branch.points
    assert branch.periods == 1 and all(p.periods == 1 for p in pts)
    assert pts[0].value == pytest.approx(LO, abs=1e-12)
    assert pts[-1].value == pytest.approx(HI, abs=1e-12), branch.message
    left, right = folds
    assert LO < left.value < right.value < HI
    # The parameter turns exactly twice along the branch, at the two folds: no point
    # of the lower or unstable part lies beyond the right fold, none of the unstable
    # or upper part before the left one.
    values = np.array([p.value for p in pts])
    assert np.count_nonzero(np.diff(np.sign(np.diff(values)))) == 2
    lower, unstable, upper = parts
    assert all(p.value <= right.value for p in lower + unstable)
    assert all(p.value >= left.value for p in unstable + upper)
    # Stability changes at the folds and nowhere else.
    assert all(p.stable for p in lower) and all(p.stable for p in upper)
    assert all(p.stable is False for p in unstable)
    assert max(_x_max(p) for p in lower) < min(_x_max(p) for p in unstable)
    for fold in folds:  # the fold's orbit lies between the branch points around it
        a, b = pts[fold.index - 1], pts[fold.index]
        assert min(_x_max(a), _x_max(b)) <= fold.outputs["x"]["max"] <= max(_x_max(a),
                                                                            _x_max(b))
    # No contact on the back flank anywhere: single-sided impacts.
    assert min(p.outputs["x"]["min"] for p in pts) > -1.0


def test_every_doubling_and_fold_the_points_show_is_reported(model, result):
    """Where the reported points show a multiplier crossing -1 or the branch turning
    back, a period doubling or a fold is named. The default clearance model's period-2
    branch doubles again near omega = 0.9367 between two points found at a fixed
    parameter value; the search that locates it once measured its steps along the
    tangent, not as the corrector takes them, and lost it."""
    assert unreported_bifurcations(result) == []
    default = pwsys.continuation(model, "omega", 0.5, 1.5, max_points=300)
    assert unreported_bifurcations(default) == []
    # (the step control decides how far 300 points go: the doubling must be within them)
    assert max(p.value for p in default.branches[1].points) > 0.94
    doublings = [s.value for s in default.special_points
                 if s.type == "period_doubling" and s.branch == 1]
    assert any(abs(v - 0.93667069) < 1e-6 for v in doublings), doublings


def test_each_fold_has_a_multiplier_at_plus_one(folds):
    for fold in folds:
        mu = np.array([complex(re, im) for re, im in fold.floquet_multipliers])
        # measured: 1e-15 at the left fold, 1e-14 at the right one
        assert np.min(np.abs(mu - 1.0)) <= 1e-6, (fold.value, mu)


def test_the_folds_bound_where_two_orbits_exist(model, result, folds):
    """1e-8 inside each fold Newton finds two orbits, a stable and an unstable one, from
    the branch points either side of the fold; 1e-8 outside it finds none."""
    pts = result.branches[0].points
    for fold in folds:
        a, b = pts[fold.index - 1], pts[fold.index]
        inside = np.sign(a.value - fold.value)
        guesses = [_phase0_guess(model, p) for p in (a, b)]
        for side, d in ((inside, 1e-8), (-inside, 1e-8)):
            omega = fold.value + side * d
            orbits = [pwsys.steady_state(model, params={**PARAMS, "omega": omega},
                                         guess=g, attracting=False, max_periods=0)
                      for g in guesses]
            if side == inside:
                assert all(o.converged and o.periods == 1 for o in orbits), omega
                assert {o.stable for o in orbits} == {True, False}, omega
                assert abs(orbits[0].outputs["x"].max - orbits[1].outputs["x"].max) > 1e-6
            else:
                assert not any(o.converged for o in orbits), omega


def test_sweeps_up_and_down_jump_at_the_folds(up, down, folds):
    left, right = folds
    for sweep in (up, down):
        assert all(q.converged and q.stable and q.periods == 1 for q in sweep.points)
    for sweep, fold in ((up, right), (down, left)):
        x = np.array([_x_max(q) for q in sweep.points])
        k = int(np.argmax(np.abs(np.diff(x))))  # the jump: between points k and k + 1
        a, b = sweep.points[k].value, sweep.points[k + 1].value
        assert min(a, b) < fold.value < max(a, b)
        assert abs(x[k + 1] - x[k]) > 0.05
    # Hysteresis: up, the jump is up (onto the large orbit); down, it is down.
    x_up = np.array([_x_max(q) for q in up.points])
    x_down = np.array([_x_max(q) for q in down.points])
    assert np.max(np.diff(x_up)) > 0.05 and np.min(np.diff(x_down)) < -0.05


def _branch_orbit_there(model, q, part):
    """Whether sweep point ``q`` is the orbit of ``part`` of the branch: Newton from
    ``q``'s orbit at the value of the part's point nearest ``q`` gives that point."""
    p = min(part, key=lambda p: abs(p.value - q.value))
    assert abs(p.value - q.value) <= 0.03
    # A sweep point's state is at the model's initial phase, as OrbitGuess reads it.
    assert q.t0 == 0.0
    orbit = pwsys.steady_state(model, params={**PARAMS, "omega": p.value},
                               guess=pwsys.OrbitGuess(x0=np.array(q.x0), mode0=q.mode0,
                                                      periods=q.periods),
                               attracting=False)
    return (orbit.converged and orbit.stable
            and abs(orbit.outputs["x"].max - _x_max(p)) <= SAME * abs(_x_max(p)))


def test_every_sweep_point_is_on_a_stable_part_of_the_branch(model, up, down, folds, parts):
    """Up, the sweep stays on the lower part until the right fold, then on the upper
    part; down, on the upper part until the left fold, then on the lower part."""
    left, right = folds
    lower, _, upper = parts
    for sweep, on_lower in ((up, lambda v: v < right.value),
                            (down, lambda v: v < left.value)):
        wrong = [q.value for q in sweep.points
                 if not _branch_orbit_there(model, q, lower if on_lower(q.value) else upper)]
        assert not wrong, wrong


@pytest.mark.parametrize("lo, hi, start", [(0.45, 1.2, 0.7)])
def test_the_branch_turns_only_at_its_folds(lo, hi, start):
    """Moving the section off a transition must not turn the branch back: the parameter
    reverses only at the two folds, each reported once, from any start."""
    r = pwsys.continuation(pwsys.load(CLEARANCE), "omega", lo, hi,
                           params={"F1": 0.02}, start=start)
    v = np.array([p.value for p in r.branches[0].points])
    turns = np.nonzero(np.diff(np.sign(np.diff(v))))[0] + 1
    folds = [s for s in r.special_points if s.type == "fold"]
    assert len(folds) == 2 and len(turns) == 2
    for i in turns:
        assert min(abs(i - s.index) for s in folds) <= 1
    assert v.min() == pytest.approx(lo) and v.max() == pytest.approx(hi)
