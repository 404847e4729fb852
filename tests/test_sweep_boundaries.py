"""Sweeps (serial, local processes, a real Dask LocalCluster) and linear-theory boundaries.

The boundary intervals (Duan & Singh 2006, Section 4 / Fig 5) are checked
against the nonlinear model: on a grid on both sides of every edge, inside a
predicted pure-stick range the steady state has no transition; outside it,
transitions occur. The Fig 5 trends (upper threshold falls with I2, the
regime narrows with Tsf, widens with Tp) are checked too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pwsys
from pwsys.analysis.boundaries import boundaries, harmonic_response
from pwsys.analysis.periodic import steady_state
from pwsys.analysis.sweep import sweep

ROOT = Path(__file__).resolve().parents[1]
PATH = ROOT / "models" / "driveline.yaml"
TEXT = PATH.read_text(encoding="utf-8")
DRIVELINE = pwsys.load(PATH)


def test_harmonic_response_is_the_stick_closed_form() -> None:
    hm = DRIVELINE.instantiate({"f": 5.0})
    X = harmonic_response(hm, hm.mode_index("stick"))
    p = hm.parameters
    Ieq = p["I3"] * (p["I1"] + p["I2"]) / (p["I1"] + p["I2"] + p["I3"])
    Teq = p["Tp"] * p["I3"] / (p["I1"] + p["I2"] + p["I3"])
    w = 2 * np.pi * 5.0
    # delta2 = Tm/K + Teq/|Z| sin(wt - psi): coefficients of [1, sin wt, cos wt].
    z = complex(p["K"] - Ieq * w**2, p["C"] * w)
    amp, psi = Teq / abs(z), np.angle(z)
    assert np.allclose(X[2], [p["Tm"] / p["K"], amp * np.cos(psi), -amp * np.sin(psi)],
                       rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("fixed", [{}, {"I2": 0.08}, {"Tsf": 450.0}, {"Tp": 150.0}])
def test_boundaries_agree_with_nonlinear_steady_states(fixed: dict) -> None:
    res = boundaries(DRIVELINE.instantiate, "f", 0.5, 40.0, fixed=fixed, num=200)
    assert res.intervals, "a stick-slip regime exists for these parameters"
    edges = [e for iv in res.intervals for e in iv if 0.5 < e < 40.0]
    assert edges
    for e in edges:
        for rel in (1e-3, 1e-2):
            for f in (e * (1 - rel), e * (1 + rel)):
                orbit = steady_state(DRIVELINE.instantiate({**fixed, "f": f}))
                assert orbit.converged
                slips = orbit.transitions_per_period > 0
                assert slips == res.contains(f), (fixed, e, f, orbit.transitions_per_period)


def test_fig5_trends() -> None:
    def upper(**fixed: float) -> float:
        return boundaries(DRIVELINE.instantiate, "f", 0.5, 40.0, fixed=fixed).intervals[-1][1]

    def width(**fixed: float) -> float:
        iv = boundaries(DRIVELINE.instantiate, "f", 0.5, 40.0, fixed=fixed).intervals
        return sum(b - a for a, b in iv)

    uppers = [upper(I2=v) for v in (0.002, 0.02, 0.04, 0.08)]
    assert all(a > b for a, b in zip(uppers, uppers[1:], strict=False))  # Fig 5a
    widths = [width(Tsf=v) for v in (250, 350, 450, 550)]
    assert all(a > b for a, b in zip(widths, widths[1:], strict=False))  # Fig 5b
    widths = [width(Tp=v) for v in (150, 250, 350)]
    assert all(a < b for a, b in zip(widths, widths[1:], strict=False))  # Fig 5c


def test_sweep_serial_matches_single_steady_states() -> None:
    values = np.linspace(3.0, 30.0, 10)
    ticks = []
    res = sweep(TEXT, str(PATH), "f", values, progress=lambda d, t: ticks.append(d))
    assert ticks[-1] == len(values)
    assert all(p.converged for p in res.points)
    for p in res.points[::3]:
        single = steady_state(DRIVELINE.instantiate({"f": p.value}))
        assert p.outputs["delta2"]["max"] == pytest.approx(single.outputs["delta2"].max,
                                                           rel=1e-9)


def test_numpy_sweep_with_predictors_matches_cold_steady_states() -> None:
    """Through stick-slip (secant predictor, fixed-sequence solve) and into pure stick
    (no transitions: one linear solve), the numpy path's continuation lands on the
    orbits the compiled kernel finds from rest."""
    values = np.linspace(6.0, 17.0, 12)
    res = sweep(TEXT, str(PATH), "f", values, engine="numpy")
    assert all(p.converged and p.engine == "numpy" for p in res.points)
    assert {p.transitions_per_period for p in res.points} >= {0.0, 2.0, 6.0}
    for p in res.points[::2]:
        single = steady_state(DRIVELINE.instantiate({"f": p.value}), engine="compiled")
        assert p.transitions_per_period == single.transitions_per_period
        for key in ("delta2", "Tf"):
            for stat in ("max", "min", "rms"):
                assert p.outputs[key][stat] == pytest.approx(
                    getattr(single.outputs[key], stat), rel=1e-9, abs=1e-12), (p.value, key)


def test_secant_predictor_only_between_orbits_of_one_structure() -> None:
    from types import SimpleNamespace

    from pwsys.analysis.periodic import OrbitGuess
    from pwsys.analysis.sweep import _predict

    def orbit(x, times, mode="stick", path=("stick", "slip", "stick"), period=1.0):
        trs = [SimpleNamespace(t=t, source=path[k], target=path[k + 1],
                               name=f"{path[k]}->{path[k + 1]}") for k, t in enumerate(times)]
        return SimpleNamespace(x0=np.array(x, dtype=float), transitions=trs, mode0=mode,
                               periods=1, t0=0.0, forcing_period=period)

    values = [1.0, 1.5, 2.5]
    a, b = orbit([1.0, 2.0], [0.2, 0.6]), orbit([2.0, 1.0], [0.6, 1.3], period=2.0)
    g = _predict((b, a), values, 2)
    assert isinstance(g, OrbitGuess) and g.mode0 == "stick" and g.periods == 1
    assert np.allclose(g.x0, [4.0, -1.0])  # exact for x linear in the value
    # Phases (fractions of each orbit's own period) extrapolated the same way.
    assert np.allclose(g.phases, [0.3 + 2 * (0.3 - 0.2), 0.65 + 2 * (0.65 - 0.6)])
    assert g.transitions == tuple(b.transitions)
    # Extrapolated phases out of order or out of the period: the last orbit's own.
    b2 = orbit([2.0, 1.0], [0.3, 0.5], period=2.0)
    assert np.allclose(_predict((b2, a), values, 2).phases, [0.15, 0.25])
    c = orbit([2.0, 1.0], [0.1, 0.2, 0.3, 0.4], path=("stick", "slip", "stick", "slip",
                                                      "stick"))
    assert _predict((c, a), values, 2) is c  # other structure: last orbit
    d = orbit([2.0, 1.0], [0.3, 0.5], path=("stick", "back", "stick"))
    assert _predict((d, a), values, 2) is d  # same count, other transitions
    e = orbit([2.0, 1.0], [0.3, 0.5], "slip", path=("slip", "stick", "slip"))
    assert _predict((e, a), values, 2) is e
    f = orbit([2.0, 1.0], [])
    assert _predict((f, a), values, 2) is f  # one mode: steady_state's step
    assert _predict(None, values, 2) is None


def test_sweep_with_local_processes_equals_serial() -> None:
    values = np.linspace(3.0, 30.0, 12)
    serial = sweep(TEXT, str(PATH), "f", values, fixed={"Tsf": 300})
    parallel = sweep(TEXT, str(PATH), "f", values, fixed={"Tsf": 300}, workers=2)
    assert np.allclose(serial.metric("delta2", "max"), parallel.metric("delta2", "max"),
                       rtol=1e-9)
    assert [p.value for p in parallel.points] == list(values)


def test_sweep_on_a_dask_local_cluster() -> None:
    distributed = pytest.importorskip("distributed")
    values = np.linspace(5.0, 20.0, 8)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        res = sweep(TEXT, str(PATH), "f", values, executor=client.get_executor(), chunk=3)
    serial = sweep(TEXT, str(PATH), "f", values)
    assert np.allclose(res.metric("delta2", "rms"), serial.metric("delta2", "rms"), rtol=1e-9)
