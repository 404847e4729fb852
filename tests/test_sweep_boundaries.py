"""Frequency sweeps and linear-theory stick-slip boundaries (Duan & Singh 2006, Sec. 4).

Boundaries: the scan's margin equals the closed form of the locked driveline
(eq 9's harmonic response put into eq 29: ``max |Gamma| - Tsf``), its edges
are the closed form's roots, and the nonlinear model agrees: on both sides of
every edge the steady state has transitions exactly where the linear theory
says the clutch slips. The Fig 5 trends hold (the upper threshold falls with
I2, the regime narrows as Tsf grows and widens with Tp).

Sweeps: every point is the steady state found from rest at that value (the
continuation from the previous points changes nothing but the start), through
stick-slip and into pure stick; each point keeps what runs its orbit again
(``t0``, ``period``, ``x0``, ``mode0``) and its stability is what its Floquet
multipliers say; a point whose parameters are unusable fails alone.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import load_model
from scipy.optimize import brentq

import pwsys


def driveline() -> pwsys.CompiledModel:
    return load_model("driveline")


def margin_closed_form(p: dict, f: np.ndarray) -> np.ndarray:
    """max |Gamma(t)| - Tsf over a period of the locked response (eqs 9, 29):
    ``Gamma = Tm + Im(Z e^{i w t})`` with the phasor ``Z`` written out by hand."""
    I1, I2, I3, C, K, Tm, Tp, Tsf = (p[k] for k in ("I1", "I2", "I3", "C", "K", "Tm", "Tp",
                                                     "Tsf"))
    w = 2 * np.pi * np.asarray(f, dtype=float)
    Ieq = I3 * (I1 + I2) / (I1 + I2 + I3)
    Teq = Tp * I3 / (I1 + I2 + I3)
    # delta2 = Tm/K + Im(D e^{i w t}), D = Teq / (K - Ieq w^2 + i C w)  (eq 9)
    D = Teq / (K - Ieq * w**2 + 1j * C * w)
    # Gamma = [I2 (Te - C delta2') + I1 K delta2] / (I1 + I2)  (eq 29)
    Z = (I2 * Tp + (I1 * K - 1j * I2 * C * w) * D) / (I1 + I2)
    return abs(Tm) + np.abs(Z) - Tsf


@pytest.mark.parametrize("fixed", [{}, {"I2": 0.08}, {"Tsf": 450.0}, {"Tp": 150.0}])
def test_boundary_margin_and_edges_are_the_closed_form(fixed: dict) -> None:
    res = pwsys.boundaries(driveline(), "f", 0.5, 40.0, params=fixed, num=200)
    p = driveline().parameters(fixed)
    assert res.mode == "stick" and res.parameter == "f" and res.range == (0.5, 40.0)
    np.testing.assert_allclose(res.values, np.linspace(0.5, 40.0, 200))
    want = margin_closed_form(p, res.values)
    assert np.max(np.abs(res.margin - want)) <= 1e-9 * p["Tsf"]
    edges = [e for iv in res.intervals for e in iv if 0.5 < e < 40.0]
    roots = [brentq(lambda f: margin_closed_form(p, f), a, b, xtol=1e-14)
             for a, b in zip(res.values[:-1], res.values[1:], strict=True)
             if (margin_closed_form(p, a) > 0) != (margin_closed_form(p, b) > 0)]
    assert len(edges) == len(roots) > 0
    assert np.allclose(edges, roots, rtol=0, atol=1e-9)
    for f in np.linspace(0.5, 40.0, 97):
        assert res.contains(f) == (margin_closed_form(p, f) > 0) or \
            min(abs(f - e) for e in edges) < 1e-9
    # The locked intervals are the complement within the range.
    cuts = sorted(x for iv in res.intervals + res.locked_intervals for x in iv)
    assert cuts[0] == 0.5 and cuts[-1] == 40.0
    assert res.as_dict()["intervals"] == res.intervals


@pytest.mark.slow
@pytest.mark.parametrize("fixed", [{}, {"I2": 0.08}, {"Tsf": 450.0}, {"Tp": 150.0}])
def test_boundaries_agree_with_nonlinear_steady_states(fixed: dict) -> None:
    res = pwsys.boundaries(driveline(), "f", 0.5, 40.0, params=fixed, num=200)
    assert res.intervals, "a stick-slip regime exists for these parameters"
    edges = [e for iv in res.intervals for e in iv if 0.5 < e < 40.0]
    assert edges
    for e in edges:
        for rel in (1e-3, 1e-2):
            for f in (e * (1 - rel), e * (1 + rel)):
                orbit = pwsys.steady_state(driveline(), params={**fixed, "f": f})
                assert orbit.converged
                slips = orbit.transitions_per_period > 0
                assert slips == res.contains(f), (fixed, e, f, orbit.transitions_per_period)


def test_fig5_trends() -> None:
    def intervals(**fixed: float) -> list[list[float]]:
        return pwsys.boundaries(driveline(), "f", 0.5, 40.0, params=fixed, num=100).intervals

    uppers = [intervals(I2=v)[-1][1] for v in (0.002, 0.02, 0.04, 0.08)]
    assert all(a > b for a, b in zip(uppers, uppers[1:], strict=False))  # Fig 5a
    widths = [sum(b - a for a, b in intervals(Tsf=v)) for v in (250, 350, 450, 550)]
    assert all(a > b for a, b in zip(widths, widths[1:], strict=False))  # Fig 5b
    widths = [sum(b - a for a, b in intervals(Tp=v)) for v in (150, 250, 350)]
    assert all(a < b for a, b in zip(widths, widths[1:], strict=False))  # Fig 5c


def test_boundaries_errors() -> None:
    with pytest.raises(pwsys.ParameterError, match="unknown parameter 'g'"):
        pwsys.boundaries(driveline(), "g", 1.0, 2.0)
    with pytest.raises(pwsys.ParameterError, match="lo < hi"):
        pwsys.boundaries(driveline(), "f", 2.0, 1.0)
    with pytest.raises(pwsys.ParameterError, match="must be > 0"):
        pwsys.boundaries(driveline(), "f", -1.0, 2.0)
    with pytest.raises(KeyError, match="no mode"):
        pwsys.boundaries(driveline(), "f", 1.0, 2.0, mode="glide")


# ------------------------------------------------------------------------ sweeps
@pytest.fixture(scope="module")
def sweep_6_17() -> pwsys.SweepResult:
    ticks: list[tuple[int, int]] = []
    res = pwsys.sweep(driveline(), "f", np.linspace(6.0, 17.0, 12),
                      progress=lambda d, t: ticks.append((d, t)))
    assert ticks[-1] == (12, 12) and all(t == 12 for _, t in ticks)
    assert [d for d, _ in ticks] == sorted(d for d, _ in ticks)
    return res


def test_sweep_points_are_the_cold_steady_states(sweep_6_17) -> None:
    """Through stick-slip (two and six transitions per period) into pure stick, each
    continued point is the orbit found from rest at its value."""
    res = sweep_6_17
    assert res.model == "driveline" and res.parameter == "f" and res.fixed == {}
    assert np.array_equal(res.values, np.linspace(6.0, 17.0, 12))
    assert all(p.converged and p.method in ("shooting", "integration") for p in res.points)
    assert {p.transitions_per_period for p in res.points} >= {0.0, 2.0, 6.0}
    for p in res.points:
        cold = pwsys.steady_state(driveline(), params={"f": p.value})
        assert p.transitions_per_period == cold.transitions_per_period
        assert p.sequence == list(cold.sequence) and p.periods == cold.periods
        for key in ("delta2", "Tf", "delta2_dot"):
            for stat in ("max", "min", "mean", "rms"):
                assert p.outputs[key][stat] == pytest.approx(
                    getattr(cold.outputs[key], stat), rel=1e-9, abs=1e-9), (p.value, key)
        assert res.metric("delta2", "max")[res.points.index(p)] == p.outputs["delta2"]["max"]


def test_sweep_points_run_their_orbit_again(sweep_6_17) -> None:
    for p in sweep_6_17.points:
        t1 = p.t0 + p.period
        run = pwsys.simulate(driveline(), t1, params={"f": p.value}, t0=p.t0,
                             x0=np.array(p.x0), mode=p.mode0, t_out=np.array([t1]))
        assert [tr.name for tr in run.transitions] == p.sequence
        assert np.allclose(run.final_state[1:], p.x0[1:], rtol=1e-9, atol=1e-9)
        moduli = np.abs([complex(*m) for m in p.floquet_multipliers])
        assert p.stable == bool(np.all(moduli < 1))
        assert sum(p.mode_fraction.values()) == pytest.approx(1.0, abs=1e-12)


def test_sweep_document_round_trip(sweep_6_17) -> None:
    doc = sweep_6_17.as_dict()
    back = [pwsys.SweepPoint.from_dict(d) for d in doc["points"]]
    assert [b.as_dict(sweep_6_17.state_names) for b in back] == doc["points"]
    assert set(doc["points"][0]["x0"]) == set(sweep_6_17.state_names)  # a map, as in steady


def test_sweep_with_fixed_parameters_and_errors() -> None:
    res = pwsys.sweep(driveline(), "Tsf", [250.0, 450.0], params={"f": 10.0})
    slips = [p.entries_per_period["slip_pos"] + p.entries_per_period["slip_neg"]
             for p in res.points]
    assert slips == [2.0, 1.0]  # Fig 15a
    assert res.fixed == {"f": 10.0}
    with pytest.raises(pwsys.ParameterError, match="unknown parameter"):
        pwsys.sweep(driveline(), "g", [1.0])
    with pytest.raises(pwsys.ParameterError, match="swept and fixed"):
        pwsys.sweep(driveline(), "f", [1.0], params={"f": 2.0})
    with pytest.raises(pwsys.ParameterError, match="finite"):
        pwsys.sweep(driveline(), "f", [1.0, float("inf")])


FORCED = """
model: forced_mass
parameters: {m: {value: 1.0, min: 0}, k: 1.0, c: 0.1, F: 1.0, w: 1.3}
states: {x: , v: }
inputs: {u: F*sin(w*t)}
flow: {x: v, v: (u - k*x - c*v)/m}
modes:
  only:
    transitions:
      - {to: only, guard: x - 10, direction: rising}
initial: {mode: only}
"""


@pytest.mark.parametrize(("model", "parameter", "values", "bad", "message"), [
    ("bilinear", "C", [1.0, -1.0, 1.2], 1, "parameter C = -1 is below its minimum 0"),
    ("bilinear", "C", [-1.0, 1.0, 1.2], 0, "parameter C = -1 is below its minimum 0"),
    (FORCED, "m", [1.0, 0.0, 1.1], 1, "not finite"),
])
def test_bad_points_fail_alone(model, parameter, values, bad, message) -> None:
    model = load_model(model) if model == "bilinear" else pwsys.loads(FORCED)
    res = pwsys.sweep(model, parameter, values)
    for k, p in enumerate(res.points):
        assert p.converged == (k != bad), (k, p.message)
    assert message in res.points[bad].message and res.points[bad].method == "error"
    # The point after a failed one is still found (the continuation restarts).
    good = pwsys.steady_state(model, params={parameter: values[-1]})
    assert res.points[-1].outputs["x" if parameter == "m" else "delta2"]["max"] == \
        pytest.approx(good.outputs["x" if parameter == "m" else "delta2"].max, rel=1e-9)


def test_sweep_of_a_test_model_family() -> None:
    """The README's example model: a sweep of f, the mean load follows nothing."""
    osc = load_model("tests/models/coulomb_oscillator.yaml")
    res = pwsys.sweep(osc, "f", [0.8, 1.2, 3.0])
    assert all(p.converged for p in res.points)
    assert res.points[0].transitions_per_period > 0


def test_results_print_as_a_summary() -> None:
    """A result's repr says what it holds in one line, not every orbit (a 200-point sweep
    printed every point: 75 kB)."""
    model = load_model("driveline")
    sweep = pwsys.sweep(model, "f", np.linspace(5.0, 9.0, 12))
    text = repr(sweep)
    assert text.startswith("SweepResult(") and "12 points from 5 to 9: 12 periodic" in text
    assert len(text) < 200
    bounds = pwsys.boundaries(model, "f", 1.0, 20.0, num=40)
    assert "intervals=[[" in repr(bounds) and "margin" not in repr(bounds)
    branch = pwsys.continuation(model, "f", 6.0, 6.4, max_points=5)
    assert repr(branch).startswith("ContinuationResult(") and len(repr(branch)) < 300


def test_a_point_of_the_json_runs_again(sweep_6_17) -> None:
    """A sweep point as written to JSON (x0 a map) re-simulates its orbit exactly."""
    import json

    doc = json.loads(json.dumps(sweep_6_17.as_dict()))
    p = doc["points"][3]
    run = pwsys.simulate(driveline(), p["t0"] + p["period"], params={"f": p["value"]},
                         t0=p["t0"], x0=p["x0"], mode=p["mode0"], t_out=[p["t0"] + p["period"]])
    for name, value in p["x0"].items():
        if name != "delta1":  # cyclic
            assert abs(run[name][-1] - value) <= 1e-8 * (1 + abs(value)), name
    with pytest.raises(ValueError, match="missing delta2"):
        pwsys.simulate(driveline(), 1.0, x0={"delta1": 0, "delta1_dot": 0, "delta2_dot": 0})
