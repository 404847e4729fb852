"""The bundled CoupledClutches against an independent reference (reference_clutches.py).

The reference writes Modelica's Rotational.Examples.CoupledClutches again from its
physics (four speeds, explicit clutch modes, the 3^k enumeration at every event,
scipy's DOP853) without pwsys. pwsys must make the same clutch mode changes
(the schedules' own phase changes aside), at the same times, with the same speeds.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from reference_clutches import CLUTCHES, Params, coupled_clutches_reference

import pwsys

T_END = 1.5
GRID = np.linspace(0.0, T_END, 3001)
# The product mode names: element modes joined by "__" in this order.
ELEMENTS = (*CLUTCHES, "step2", "step3")


@cache
def reference():
    return coupled_clutches_reference(t_end=T_END)


@cache
def runs():
    model = pwsys.load("coupled_clutches")
    traj = pwsys.simulate(model, t_end=T_END, t_out=GRID)
    return traj, reference()


def clutch_changes(traj: pwsys.Trajectory) -> list[tuple[float, str, str, str]]:
    """(t, clutch, old mode, new mode) of every clutch whose mode a transition changes."""
    out = []
    for tr in traj.transitions:
        before = dict(zip(ELEMENTS, tr.source.split("__"), strict=True))
        after = dict(zip(ELEMENTS, tr.target.split("__"), strict=True))
        for c in CLUTCHES:
            if before[c] != after[c]:
                out.append((tr.t, c, before[c], after[c]))
                assert f"{c} {before[c]}->{after[c]}" in tr.name, tr.name
    return out


def test_reference_keeps_the_momentum_balance():
    """The reference itself: total momentum = 10 + the drive's impulse (the clutches'
    torques are internal), every event decided by exactly one combination."""
    ref = reference()
    impulse = 10 / (2 * np.pi * 5) * (1 - np.cos(2 * np.pi * 5 * GRID))
    assert np.abs(ref.speeds(GRID).sum(axis=1) - (10 + impulse)).max() < 1e-12
    assert all(n == 1 for *_, n, _ in ref.decisions)


@pytest.mark.slow
def test_run_completes():
    traj, _ = runs()
    assert traj.completed, traj.message
    assert np.array_equal(traj.t, GRID)


@pytest.mark.slow
def test_same_clutch_mode_changes_at_the_same_times():
    traj, ref = runs()
    got = clutch_changes(traj)
    want = [(c.t, c.clutch, c.source, c.target) for c in ref.changes]
    assert [g[1:] for g in got] == [w[1:] for w in want]
    dt = np.abs(np.array([g[0] for g in got]) - np.array([w[0] for w in want]))
    assert dt.max() < 1e-9, dt   # found: ~2e-14 s
    # the sequence itself, written out (the reference's, DOP853 vs Radau within 1e-13 s)
    assert [(round(w[0], 9), *w[1:]) for w in want] == [
        (0.4, "clutch2", "free", "forward"),
        (0.709621475, "clutch2", "forward", "stuck"),
        (0.791662359, "clutch1", "forward", "stuck"),
        (0.831108506, "clutch1", "stuck", "forward"),
        (0.9, "clutch3", "free", "forward"),
        (0.906850193, "clutch1", "forward", "stuck"),
        (1.00029586, "clutch1", "stuck", "forward"),
        (1.143967492, "clutch3", "forward", "stuck"),
        (1.25, "clutch1", "forward", "free"),
    ]


@pytest.mark.slow
def test_speeds_on_a_dense_grid():
    traj, ref = runs()
    got = np.column_stack([traj["J1_w"], traj["J2_w"], traj["J3_w"], traj["J4_w"]])
    err = np.abs(got - ref.speeds(GRID)).max()
    assert err < 1e-8, err   # found: 2.3e-13 rad/s


@pytest.mark.slow
def test_modes_at_the_samples():
    """The clutch modes pwsys reports at each sample are the reference's there (samples
    away from the events by more than the event-time tolerance)."""
    traj, ref = runs()
    event_times = np.array([c.t for c in ref.changes])
    for t, name in zip(traj.t, traj.mode_name_at_samples(), strict=True):
        if np.min(np.abs(event_times - t)) < 1e-9:
            continue
        assert tuple(name.split("__")[:3]) == ref.modes_at(float(t)), t


# (parameters, how many events have two consistent combinations): there a slip ends
# where sticking and slipping on are both consistent (the stuck torque between the
# kinetic and the static limit); pwsys sticks (Modelica's rule), as prefer_stuck does.
VARIANTS = [
    ({"T1": 25.0, "mu": 0.8}, 1),
    ({"T1": 28.112, "mu": 0.396, "peak": 1.461, "w0": 3.175, "f1": 6.988}, 3),
    ({"T1": 27.446, "mu": 0.882, "peak": 1.356, "w0": 3.901, "f1": 7.039}, 0),
]


@pytest.mark.slow
@pytest.mark.parametrize(("params", "ties"), VARIANTS,
                         ids=[",".join(f"{k}={v}" for k, v in p.items()) for p, _ in VARIANTS])
def test_parameter_variants(params, ties):
    model = pwsys.load("coupled_clutches")
    traj = pwsys.simulate(model, t_end=T_END, t_out=GRID, params=params)
    ref = coupled_clutches_reference(t_end=T_END, params=Params(**params), prefer_stuck=True)
    assert traj.completed, traj.message
    assert len(ref.ties) == ties
    got = clutch_changes(traj)
    want = [(c.t, c.clutch, c.source, c.target) for c in ref.changes]
    assert [g[1:] for g in got] == [w[1:] for w in want]
    assert max(abs(g[0] - w[0]) for g, w in zip(got, want, strict=True)) < 1e-9
    speeds = np.column_stack([traj["J1_w"], traj["J2_w"], traj["J3_w"], traj["J4_w"]])
    assert np.abs(speeds - ref.speeds(GRID)).max() < 1e-8
