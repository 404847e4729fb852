"""Continuation of periodic orbits and their bifurcations, against closed forms.

The impact oscillator (``models/impact.yaml``): without impacts its orbit is the
linear response of amplitude ``X = A / sqrt((k - m w^2)^2 + (c w)^2)``, which
grazes the stop at ``X = d``; the roots of that condition are the closed-form
grazing frequencies. Above resonance the impacting branch folds back (a multiplier
through +1) and ends at the upper grazing point; below it the impacting orbit
period-doubles (a multiplier through -1).
"""

from pathlib import Path

import numpy as np
import pytest
from helpers import unreported_bifurcations
from scipy.optimize import minimize_scalar

import pwsys

MODELS = Path(__file__).resolve().parents[1] / "models"


@pytest.fixture(scope="module")
def impact():
    return pwsys.load(MODELS / "impact.yaml")


def _grazing_frequencies(m=1.0, c=0.1, k=1.0, A=0.5, d=1.0):
    # (k - m w^2)^2 + (c w)^2 = (A/d)^2, a quadratic in w^2
    w2 = np.roots([m * m, c * c - 2 * k * m, k * k - (A / d) ** 2])
    return np.sort(np.sqrt(w2[w2 > 0].real))


def _amplitude(w, m=1.0, c=0.1, k=1.0, A=0.5):
    return A / np.hypot(k - m * w * w, c * w)


@pytest.fixture(scope="module")
def below(impact):
    return pwsys.continuation(impact, "omega", 0.4, 1.0)


@pytest.fixture(scope="module")
def above(impact):
    return pwsys.continuation(impact, "omega", 0.95, 1.6, start=1.0)


def test_the_free_branch_is_the_linear_response(below):
    points = below.branches[0].points
    assert len(points) > 10
    for p in points:
        if p.transitions_per_period == 0:
            X = _amplitude(p.value)
            assert abs(p.outputs["x"]["max"] - X) <= 1e-9 * X
            assert p.stable


def test_grazing_is_located_on_the_closed_form(below):
    g_lo, _ = _grazing_frequencies()
    grazing = [s for s in below.special_points if s.type == "grazing"]
    assert len(grazing) == 1
    assert abs(grazing[0].value - g_lo) <= 1e-8 * g_lo
    assert "x - d" in grazing[0].detail
    assert abs(grazing[0].outputs["x"]["max"] - 1.0) <= 1e-8  # it touches the stop


def test_fold_period_doubling_and_grazing_of_the_impacting_branch(above):
    kinds = {s.type: s for s in above.special_points if s.branch == 0}
    assert set(kinds) >= {"fold", "period_doubling", "grazing"}
    fold = np.array([complex(*m) for m in kinds["fold"].floquet_multipliers])
    assert np.min(np.abs(fold - 1.0)) <= 1e-6
    pd = np.array([complex(*m) for m in kinds["period_doubling"].floquet_multipliers])
    assert np.min(np.abs(pd + 1.0)) <= 1e-6
    _, g_hi = _grazing_frequencies()
    assert abs(kinds["grazing"].value - g_hi) <= 1e-8 * g_hi
    # Below the fold the branch holds a stable and an unstable impacting orbit.
    assert kinds["grazing"].value < kinds["fold"].value
    pts = above.branches[0].points
    assert any(p.stable for p in pts) and any(p.stable is False for p in pts)


def test_every_doubling_and_fold_the_points_show_is_reported(below, above):
    """Where the reported points themselves show a multiplier crossing -1 or the
    branch turning back, a period doubling or a fold is named there (the arclength
    of the locating search and the corrector's are one: a doubling between points
    found at a fixed parameter value was once lost to the mismatch)."""
    assert unreported_bifurcations(below) == []
    assert unreported_bifurcations(above) == []


def test_branch_switching_at_the_period_doubling(impact, above):
    """The period-2 branch starts at the doubling: its orbits are period 2 (not the
    period-1 orbit again), and next to the doubling they approach the period-1 orbit."""
    pd = next(s for s in above.special_points if s.type == "period_doubling")
    doubled = [b for b in above.branches if b.periods == 2]
    assert len(doubled) == 1 and "period doubling" in doubled[0].message
    pts = doubled[0].points
    assert len(pts) >= 5
    first = pts[0]
    assert abs(first.value - pd.value) <= 1e-6
    assert first.periods == 2 and first.transitions_per_period == 1.0
    # Two different impacts per two periods: the orbit is not the period-1 one.
    single = pwsys.simulate(impact, first.t0 + first.period / 2, t0=first.t0,
                            x0=np.array(first.x0), mode=first.mode0,
                            params={"omega": first.value})
    assert len(single.transitions) >= 1
    gap = abs(single.final_state - np.array(first.x0)).max()
    assert gap > 1e-6


def _impacting_run(x0, t0, span, omega, m=1.0, c=0.1, k=1.0, A=0.5, d=1.0, e=0.8):
    """An independent run of the impact oscillator (solve_ivp at rtol 1e-12, impacts as
    terminal events with Newton's law): the end state, the impact times and the largest
    x between impacts (dense output, refined on a fine grid)."""
    from scipy.integrate import solve_ivp

    def rhs(t, y):
        return [y[1], (A * np.cos(omega * t) - c * y[1] - k * y[0]) / m]

    def wall(t, y):
        return y[0] - d
    wall.terminal, wall.direction = True, 1
    t, y, impacts, peaks = t0, np.array(x0, dtype=float), [], [-np.inf]
    while t < t0 + span:
        sol = solve_ivp(rhs, (t, t0 + span), y, rtol=1e-12, atol=1e-14, events=wall,
                        dense_output=True)
        grid = np.linspace(t, sol.t[-1], 200_001)
        xs = sol.sol(grid)[0]
        inner = np.flatnonzero((grid > t + 1e-3) & (grid < sol.t[-1] - 1e-3))
        if inner.size:
            i = inner[np.argmax(xs[inner])]
            top = minimize_scalar(lambda s, f=sol.sol: -f(s)[0], method="bounded",
                                  bounds=(grid[i - 1], grid[i + 1]),
                                  options={"xatol": 1e-12})
            peaks.append(-top.fun)
        t, y = sol.t[-1], sol.y[:, -1].copy()
        if sol.status == 1:
            impacts.append(t)
            y[1] = -e * y[1]
    return y, impacts, max(peaks)


def test_the_doubled_branch_ends_at_the_grazing_of_its_second_peak(above):
    """Past the doubling the period-2 orbit loses one of its two impacts (a grazing) and
    turns; on it the peak without impact rises to the stop, and the branch ends at that
    grazing point, located, not as a step that failed. Checked by an independent run
    from the located orbit: periodic, one impact per two periods, the other peak at the
    stop."""
    doubled = next(b for b in above.branches if b.periods == 2)
    ends = [s for s in above.special_points if s.type == "grazing" and s.branch == doubled.id]
    assert len(ends) == 2, [s.as_dict() for s in above.special_points]
    last = max(ends, key=lambda s: s.index)
    assert "x - d" in last.detail and "grazing point" in doubled.message
    assert abs(last.value - doubled.points[-1].value) <= 1e-6
    end, impacts, peak = _impacting_run(last.x0, last.t0, last.period, last.value)
    assert len(impacts) == 1
    np.testing.assert_allclose(end, last.x0, rtol=0, atol=1e-8)
    assert abs(peak - 1.0) <= 1e-9


def test_the_stable_branch_is_what_steady_states_find(impact, above):
    pts = [p for p in above.branches[0].points if p.stable and 1.0 <= p.value <= 1.2]
    assert pts
    for p in pts[:: max(1, len(pts) // 4)]:
        orbit = pwsys.steady_state(impact, params={"omega": p.value})
        assert orbit.converged and orbit.periods == 1
        assert abs(orbit.outputs["v"].max - p.outputs["v"]["max"]) <= 1e-8


def test_continuation_refuses_what_it_cannot_do(impact):
    with pytest.raises(pwsys.ParameterError, match="unknown parameter"):
        pwsys.continuation(impact, "nope", 0.4, 1.0)
    with pytest.raises(pwsys.ParameterError, match="A < B"):
        pwsys.continuation(impact, "omega", 1.0, 0.4)
    with pytest.raises(pwsys.ParameterError, match="outside"):
        pwsys.continuation(impact, "omega", 0.4, 1.0, start=2.0)
    with pytest.raises(pwsys.ParameterError, match="continued and fixed"):
        pwsys.continuation(impact, "omega", 0.4, 1.0, params={"omega": 0.5})


def test_a_model_packed_for_period_maps_only_has_no_wrong_outputs(impact):
    """The continuation packs most parameter values for period maps only: such a model
    runs exactly like the complete one, and its outputs and inputs are either the
    complete model's (none reads the moved parameter: they cost nothing, so they are
    there) or NaN, never other numbers."""
    base = impact.numeric({"omega": 1.0})
    for moved in ({"omega": 1.1}, {"omega": 1.0, "d": 0.9}):  # (the gap d - x reads d)
        full = impact.numeric(moved)
        maps_only = impact.numeric(moved, like=base, signals=False)
        for name in ("M", "guards", "resets", "cond_rows", "omegas", "x0"):
            assert np.array_equal(getattr(full, name), getattr(maps_only, name))
        a = pwsys.simulate(full, 20.0)
        b = pwsys.simulate(maps_only, 20.0)
        assert [t.t for t in a.transitions] == [t.t for t in b.transitions]
        outputs = ("signal_rows", "signal_quads", "input_rows")
        if "d" in moved:
            assert not maps_only.signals_made
            assert all(np.isnan(getattr(maps_only, name)).all() for name in outputs)
            assert np.isnan(b["gap"]).all()
        else:
            assert maps_only.signals_made
            for name in outputs:
                assert getattr(full, name).tobytes() == getattr(maps_only, name).tobytes()
            assert np.array_equal(a["gap"], b["gap"])


@pytest.mark.parametrize(("name", "base", "new"), [
    ("impact", {"omega": 1.0}, {"omega": 1.1}),
    ("driveline", {"f": 5.0}, {"f": 5.3}),
    ("driveline", {"f": 5.0, "I2": 0.02}, {"f": 5.0, "I2": 0.031, "Tsf": 275.0}),
    ("driveline", {"f": 5.0}, {"f": 5.0, "I2": "0.1*I1"}),
    ("bilinear", {"f": 7.0}, {"f": 9.5, "C": 2.0}),
    ("driveline", {"f": 5.0, "Tp": 400.0}, {"f": 5.3, "Tp": 400.0}),
])
def test_a_model_updated_from_another_set_is_the_one_made_from_scratch(name, base, new):
    """Updated from another set, only what reads a changed parameter is evaluated again,
    on the other values folded in: every array equals the one made from scratch, bit
    for bit (outputs, quadratic forms and inputs included)."""
    model = pwsys.load(MODELS / f"{name}.yaml")
    full = model.numeric(new)
    updated = model.numeric(new, like=model.numeric(base))
    for array in ("parameters", "M", "guards", "resets", "cond_rows", "omegas", "x0",
                  "input_rows", "signal_rows", "signal_quads"):
        a, b = getattr(full, array), getattr(updated, array)
        assert a.shape == b.shape and a.tobytes() == b.tobytes(), array


def test_updates_from_bases_that_differ_elsewhere_are_each_right():
    """The same parameter moved from two bases whose other values differ: each update
    is folded on its own base's values (not on the first base's)."""
    model = pwsys.load(MODELS / "driveline.yaml")
    for tp in (400.0, 300.0, 400.0):
        base = model.numeric({"f": 5.0, "Tp": tp, "Tm": tp / 4})
        new = {"f": 5.3, "Tp": tp, "Tm": tp / 4}
        full, updated = model.numeric(new), model.numeric(new, like=base)
        for array in ("M", "input_rows", "signal_quads", "x0"):
            assert getattr(full, array).tobytes() == getattr(updated, array).tobytes(), (tp, array)


def test_a_parameter_that_reads_the_moved_one_is_evaluated_again():
    """From ``like`` only the parameters that read a moved number are evaluated again
    (here ``d`` reads ``omega``, ``c`` reads ``k``): each set equals the one made from
    scratch, a derived value that breaks its bound is refused as from scratch, and a
    base given numbers for other names does not lend them."""
    text = (MODELS / "impact.yaml").read_text()
    text = text.replace("d:     {value: 1.0,", "d:     {value: 1.5 - omega,").replace(
        "c:     {value: 0.1,", "c:     {value: 0.1*sqrt(k),")
    model = pwsys.loads(text)
    base = model.numeric({"omega": 0.5})
    for w in (0.6, 0.9, 1.2):
        full, updated = model.numeric({"omega": w}), model.numeric({"omega": w}, like=base)
        assert updated.parameter_values()["d"] == 1.5 - w
        for array in ("parameters", "M", "guards", "resets", "x0", "signal_rows"):
            assert getattr(full, array).tobytes() == getattr(updated, array).tobytes(), array
    with pytest.raises(pwsys.ParameterError, match="parameter d = -0.1 must be > 0"):
        model.numeric({"omega": 1.6}, like=base)
    stiff = model.numeric({"omega": 0.5, "k": 4.0})
    moved = model.numeric({"omega": 0.6}, like=stiff)
    assert moved.parameter_values()["k"] == 1.0 and moved.parameter_values()["c"] == 0.1
