"""Orbit statistics of every bundled model against dense sampling, on random parameters.

The statistics of a steady state (``OutputStats``: max, min, mean, rms of every
state and output) are computed from the orbit's segments by root finding on
the flow's Taylor series and Gauss sums per search step. Here they are
compared with what sampling the re-simulated period gives, computed without
them: max and min of 20,001 samples per period plus both limits at every
event, each best peak refined twice by 401 samples across its neighbouring
intervals (the error of a sampled peak falls with the square of the spacing:
~1e-16 of the signal here); mean and rms by 16-node Gauss-Legendre on pieces
of at most 1/400 of the period between events (where signals are smooth).
Agreement to 1e-9 of the signal's size, on random parameter sets of each model
(hypothesis); this is how the old kernel's missed extrema (4e-5 off) were
found.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference as ref
from helpers import load_model
from hypothesis import HealthCheck, assume, currently_in_test_context, given, note, settings
from hypothesis import strategies as st

import pwsys

SAMPLES = 20_001
PEAKS = 6  # best local peaks refined per signal and side
TOL = 1e-9

# Random parameter ranges per model: around the defaults, across regimes
# (stick, slip, contact loss), within each parameter's declared bounds.
RANGES = {
    "driveline": {"f": (1.5, 30.0), "Tsf": (150.0, 500.0), "I2": (0.002, 0.08),
                  "Tp": (150.0, 450.0), "C": (0.2, 3.0)},
    "bilinear": {"f": (2.0, 25.0), "Tsf": (150.0, 500.0), "Tp": (150.0, 450.0)},
    "ferri_heck": {"omega": (0.4, 1.8), "f": (0.5, 4.0), "p": (0.2, 1.0), "r": (0.1, 0.5)},
    "hartung": {"omega": (0.4, 2.2), "rho_s": (0.2, 3.0), "c": (0.02, 0.3)},
    "clearance": {"omega": (0.3, 2.0), "F0": (0.0, 0.3), "F1": (0.05, 0.4), "c": (0.02, 0.2)},
    "impact": {"omega": (0.4, 2.0), "A": (0.2, 1.5), "e": (0.5, 0.95), "c": (0.05, 0.3)},
}


def _sampled(model, orbit: pwsys.PeriodicOrbit, t: np.ndarray) -> pwsys.Trajectory:
    return pwsys.simulate(model, float(t[-1]), params=orbit.parameters, t0=orbit.t0,
                          x0=orbit.x0, mode=orbit.mode0, t_out=t)


def sampled_statistics(model, orbit: pwsys.PeriodicOrbit) -> dict[str, tuple]:
    """Max, min, mean, rms of every signal over the orbit's span, from samples only."""
    t0, t1 = orbit.t0, orbit.t0 + orbit.period
    ev = np.array([tr.t for tr in orbit.transitions])
    grid = np.unique(np.r_[np.linspace(t0, t1, SAMPLES), ev, ev - 1e-12 * max(1.0, t1)]
                     .clip(t0, t1))
    run = _sampled(model, orbit, grid)
    names = list(orbit.outputs)
    best: dict[tuple[str, float], float] = {}
    windows: dict[tuple[str, float], list[tuple[float, float]]] = {}
    for name in names:
        y = run[name]
        for sign in (1.0, -1.0):
            s = sign * y
            pad = np.r_[-np.inf, s, -np.inf]
            peaks = np.flatnonzero((pad[1:-1] >= pad[:-2]) & (pad[1:-1] >= pad[2:]))
            peaks = peaks[np.argsort(-s[peaks])][:PEAKS]
            best[name, sign] = float(s.max())
            windows[name, sign] = [(grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)])
                                   for k in peaks]
    for _ in range(2):  # refine every window of every signal, with one run per round
        fine = {key: [np.linspace(lo, hi, 401) for lo, hi in ws] for key, ws in windows.items()}
        t = np.unique(np.concatenate([w for ws in fine.values() for w in ws] + [[t1]]))
        sub = _sampled(model, orbit, t)
        for (name, sign), ws in fine.items():
            y = sign * sub[name]
            new = []
            for w in ws:
                idx = np.searchsorted(t, w)
                v = y[idx]
                j = int(np.argmax(v))
                best[name, sign] = max(best[name, sign], float(v[j]))
                new.append((w[max(j - 1, 0)], w[min(j + 1, len(w) - 1)]))
            windows[name, sign] = new
    cuts = np.r_[t0, ev, t1]
    tg, wg = ref.gauss_times(cuts, (t1 - t0) / 400)
    gauss = _sampled(model, orbit, np.r_[tg, t1])
    out = {}
    for name in names:
        y = gauss[name][:-1]
        out[name] = (best[name, 1.0], -best[name, -1.0], wg @ y / (t1 - t0),
                     np.sqrt(max(wg @ y**2, 0.0) / (t1 - t0)))
    return out


@st.composite
def parameter_sets(draw, name: str) -> dict[str, float]:
    return {p: draw(st.floats(lo, hi)) for p, (lo, hi) in RANGES[name].items()}


def check_model(name: str, params: dict[str, float]) -> None:
    model = load_model(name)
    orbit = pwsys.steady_state(model, params=params, max_periods=60)
    if currently_in_test_context():
        note(f"{name} {params}")
        assume(orbit.converged)
    assert orbit.converged, orbit.message
    want = sampled_statistics(model, orbit)
    for signal, (mx, mn, mean, rms) in want.items():
        got = orbit.outputs[signal]
        size = 1.0 + max(abs(mx), abs(mn))
        for stat, value in (("max", mx), ("min", mn), ("mean", mean), ("rms", rms)):
            assert abs(getattr(got, stat) - value) <= TOL * size, (signal, stat,
                                                                    getattr(got, stat), value)
        # never a missed peak: the exact extrema are at least the sampled ones
        assert got.max >= mx - 1e-12 * size and got.min <= mn + 1e-12 * size, signal


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(RANGES))
def test_statistics_match_dense_sampling(name: str) -> None:
    @settings(max_examples=5, deadline=None,
              suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
    @given(parameter_sets(name))
    def examples(params: dict[str, float]) -> None:
        check_model(name, params)

    examples()


@pytest.mark.parametrize(("name", "params"), [
    ("driveline", {"Tp": 400.0, "f": 4.5}),  # the old kernel's 4e-5 miss (delta2 max)
    ("driveline", {"Tp": 400.0, "f": 6.0, "I2": 0.002}),  # its delta2_dot miss, 2.6e-4
    ("clearance", {"omega": 0.7}),
    ("hartung", {"omega": 1.4, "rho_s": 0.5}),
])
def test_statistics_match_dense_sampling_at_known_cases(name: str, params: dict) -> None:
    check_model(name, params)
