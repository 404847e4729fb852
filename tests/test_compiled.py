"""The compiled (numba) kernel against the numpy reference engine, on every bundled model.

Runs: the same transitions (source, target) in the same order, event times
within 1e-10 s, final states and Jacobians equal to rounding. Steady states:
the same orbit, metrics of every state and output within 1e-9 relative.
Quadratic outputs (energy, power) are also checked against a reference
neither path uses -- Gauss-Legendre with 24 nodes on pieces of at most one
radian of the exact flow (scipy ``expm``), extrema from a dense grid polished
by bounded searches (``tests/exact_work.py``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from exact_work import reference_stats
from hypothesis import given, settings
from hypothesis import strategies as st
from test_zeno import BALL

import pwsys
from pwsys.analysis.periodic import forcing_period, steady_state
from pwsys.analysis.sweep import run_chunk, sweep
from pwsys.core.arrays import arrays_of, structure_of
from pwsys.core.compiled import CompiledModelKernel, kernel_support
from pwsys.core.engine import simulate
from pwsys.errors import SimulationError

ROOT = Path(__file__).resolve().parents[1]
LINEAR = ["driveline", "bilinear", "ferri_heck", "hartung", "clearance"]
# A second operating point per model, where the orbit has other transitions.
OTHER = {"driveline": {"f": 3.0}, "bilinear": {"f": 12.0}, "ferri_heck": {"omega": 0.9},
         "hartung": {"omega": 1.1}, "clearance": {"omega": 0.4}}
EVENT_TOL = 1e-10
METRIC_TOL = 1e-9


def _model(name: str):
    return pwsys.load(ROOT / "models" / f"{name}.yaml")


def _params(name: str, which: int) -> dict:
    return {} if which == 0 else OTHER[name]


def test_bundled_linear_models_are_covered() -> None:
    for name in LINEAR:
        assert kernel_support(_model(name).instantiate()) is None, name
    reason = kernel_support(_model("driveline_smooth").instantiate())
    assert reason is not None and "non-linear" in reason


@pytest.mark.parametrize("which", [0, 1])
@pytest.mark.parametrize("name", LINEAR)
def test_runs_agree(name: str, which: int) -> None:
    hm = _model(name).instantiate(_params(name, which))
    T = forcing_period(hm)
    t_end = hm.t0 + 6 * T
    ref = simulate(hm, t_end, t_out=np.array([t_end]), sensitivity=True)
    assert ref.completed
    run = CompiledModelKernel(hm).run(hm.t0, t_end, hm.initial_state, hm.initial_mode,
                                      sensitivity=True)
    assert run is not None
    got = run.transitions
    assert [(t.source, t.target) for t in got] == [(t.source, t.target)
                                                   for t in ref.transitions]
    if got:
        dt = np.abs(np.array([t.t for t in got]) - [t.t for t in ref.transitions])
        assert dt.max() <= EVENT_TOL
    scale = 1 + np.abs(ref.final_state)
    assert np.all(np.abs(run.final_state - ref.final_state) <= 1e-9 * scale)
    assert run.final_mode == ref.final_mode
    J_ref = ref.jacobian
    assert np.abs(run.jacobian - J_ref).max() <= 1e-8 * (1 + np.abs(J_ref).max())


@pytest.mark.parametrize("which", [0, 1])
@pytest.mark.parametrize("name", LINEAR)
def test_steady_states_agree(name: str, which: int) -> None:
    hm = _model(name).instantiate(_params(name, which))
    a = steady_state(hm, engine="compiled")
    b = steady_state(hm, engine="numpy")
    assert a.engine == "compiled" and b.engine == "numpy"
    assert a.converged and b.converged
    assert a.periods == b.periods and a.mode0 == b.mode0
    assert np.all(np.abs(a.x0 - b.x0) <= 1e-9 * (1 + np.abs(b.x0)))
    assert [(t.source, t.target) for t in a.transitions] == \
        [(t.source, t.target) for t in b.transitions]
    for p, q in zip(a.transitions, b.transitions, strict=True):
        assert abs(p.t - q.t) <= EVENT_TOL
    np.testing.assert_allclose(np.abs(a.floquet_multipliers), np.abs(b.floquet_multipliers),
                               rtol=1e-7, atol=1e-9)
    assert a.stable == b.stable
    quads = {hm.output_names[k] for k, _ in hm.modes[0].output_quads}
    run = simulate(hm, a.t0 + a.period, t0=a.t0, x0=a.x0, mode=a.mode0,
                   t_out=np.array([a.t0 + a.period]))
    ref = reference_stats(hm, run.segments, a.t0, a.t0 + a.period)
    for key, sa in a.outputs.items():
        sb = b.outputs[key]
        # Relative to the signal's size: a statistic near zero (a minimum of a power that
        # touches zero) carries the rounding of the terms that cancel in it.
        size = 1 + max(abs(sb.max), abs(sb.min))
        for stat in ("max", "min", "mean", "rms"):
            x, y = getattr(sa, stat), getattr(sb, stat)
            assert abs(x - y) <= METRIC_TOL * size, (key, stat, x, y)
        if key in quads:
            mx, mn, mean, rms = ref[key]
            for got, want in ((sa.max, mx), (sa.min, mn), (sa.mean, mean), (sa.rms, rms)):
                assert abs(got - want) <= METRIC_TOL * size, (key, got, want)


def test_arrays_of_a_batch_equal_instantiate() -> None:
    cm = _model("driveline")
    sets = [{"f": 2.0}, {"f": 7.5, "Tsf": 300.0}, {"f": 31.0, "C": 2.0}]
    st_ = structure_of(cm.instantiate())
    for overrides in sets:
        P, errors = cm.parameter_table([overrides])
        assert errors == [None]
        got = cm.arrays(P, st_)
        ref = arrays_of(cm.instantiate(overrides))
        for field in ("M", "guards", "resets", "cond_rows", "signal_rows", "signal_quads",
                      "omegas", "x0"):
            np.testing.assert_array_equal(getattr(got, field), getattr(ref, field), field)


def test_parameter_table_reports_each_bad_point() -> None:
    cm = _model("driveline")
    P, errors = cm.parameter_table([{"f": 3.0}, {"f": -1.0}, {"f": 5.0}])
    assert errors[0] is None and errors[2] is None
    assert errors[1] == "parameter f = -1 must be > 0"
    assert np.isnan(P[:, 1]).all() and np.isfinite(P[:, 0]).all()


def test_sweep_paths_agree() -> None:
    path = ROOT / "models" / "driveline.yaml"
    text = path.read_text(encoding="utf-8")
    values = np.linspace(2.0, 30.0, 12)
    a = sweep(text, str(path), "f", values, engine="compiled")
    b = sweep(text, str(path), "f", values, engine="numpy")
    assert {p.engine for p in a.points} == {"compiled"}
    assert {p.engine for p in b.points} == {"numpy"}
    for p, q in zip(a.points, b.points, strict=True):
        assert p.converged and q.converged
        assert p.periods == q.periods and p.mode0 == q.mode0 and p.stable == q.stable
        assert p.transitions_per_period == q.transitions_per_period
        np.testing.assert_allclose(p.x0, q.x0, rtol=1e-9, atol=1e-9)
        for key in q.outputs:
            size = 1 + max(abs(q.outputs[key]["max"]), abs(q.outputs[key]["min"]))
            for stat in ("max", "min", "mean", "rms"):
                x, y = p.outputs[key][stat], q.outputs[key][stat]
                assert abs(x - y) <= METRIC_TOL * size, (p.value, key, stat)
        for mode, share in q.mode_fraction.items():
            # Fractions are differences of event times (each within 1e-10 s) over T.
            assert abs(p.mode_fraction[mode] - share) <= 2 * EVENT_TOL * p.value


def test_zeno_is_left_to_the_reference_engine() -> None:
    ball = pwsys.loads(BALL).instantiate()
    assert CompiledModelKernel(ball).run(0.0, 5.0, ball.initial_state, 0) is None
    assert simulate(ball, 5.0).status == "zeno"


def test_engine_errors() -> None:
    smooth = _model("driveline_smooth").instantiate()
    with pytest.raises(SimulationError, match="compiled kernel"):
        steady_state(smooth, engine="compiled")
    with pytest.raises(ValueError, match="engine"):
        steady_state(_model("driveline").instantiate(), engine="fortran")


@settings(max_examples=15, deadline=None)
@given(f=st.floats(1.0, 40.0), d2=st.floats(-0.3, 0.3), v1=st.floats(-20.0, 20.0),
       v2=st.floats(-30.0, 30.0))
def test_no_event_is_missed_either_way(f: float, d2: float, v1: float, v2: float) -> None:
    """From arbitrary states the two engines see the same transitions at the same times."""
    hm = _model("driveline").instantiate({"f": f})
    x0 = np.array([0.0, v1, d2, v2])
    mode = 0 if v1 == 0 else (1 if v1 > 0 else 2)
    t_end = 3.0 / f
    ref = simulate(hm, t_end, x0=x0, mode=mode, t_out=np.array([t_end]))
    run = CompiledModelKernel(hm).run(0.0, t_end, x0, mode)
    if ref.status != "completed":
        assert run is None
        return
    assert run is not None
    assert len(run.tr_t) == len(ref.transitions)
    if len(run.tr_t):
        assert np.abs(run.tr_t - [t.t for t in ref.transitions]).max() <= EVENT_TOL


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


@pytest.mark.parametrize(("text", "parameter", "values", "bad"), [
    (None, "C", [-1.0, 1.0, 1.2], 0),  # the first value breaks a bound
    (FORCED, "m", [1.0, 0.0, 1.1], 1),  # a flow that is not finite (m = 0)
])
def test_bad_points_fail_alone_on_both_engines(text, parameter, values, bad) -> None:
    path = ROOT / "models" / "bilinear.yaml"
    text = text if text is not None else path.read_text(encoding="utf-8")
    points = {}
    for engine in ("auto", "numpy"):
        # A chunk as a worker runs it (sweep() itself refuses a bad first value up front).
        points[engine] = run_chunk(text, str(path), parameter, values, {}, 8, 1e-10,
                                   engine=engine)
        for k, p in enumerate(points[engine]):
            assert p.converged == (k != bad), (engine, k, p.message)
    assert points["auto"][bad].message == points["numpy"][bad].message
    assert points["auto"][bad].message  # says why
