"""The fast pieces of the numpy path against independent references.

* the Taylor series of ``expm(M tau)`` (``flow.Series``) against ``scipy.linalg.expm``
  on random modes, including badly scaled ones;
* event refinement on the series against ``brentq`` on ``row @ expm(M tau) z``;
* the vectorised ``entry_signs`` against a plain per-guard loop;
* orbit metrics against Gauss-Legendre quadrature (24 nodes per radian) and
  bounded scalar searches on a dense grid, all on ``expm`` of the segments;
* outputs evaluated on first read equal the eager ones; the flow cache follows ``M``.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from exact_work import reference_stats
from scipy.optimize import brentq

import pwsys
from pwsys.analysis.metrics import segment_stats
from pwsys.analysis.periodic import steady_state
from pwsys.core import events
from pwsys.core.engine import Observer
from pwsys.core.flow import ModeFlow, Series, balanced_norm, mode_flow, mode_info
from pwsys.core.model import Guard, Mode

ROOT = Path(__file__).resolve().parents[1]
EPS = np.finfo(float).eps


def _random_mode(rng: np.random.Generator, n: int, scale_spread: float = 1.0) -> Mode:
    """A damped random mode with a harmonic input, states in units that differ by
    up to ``scale_spread`` (a diagonal similarity: same spectrum, large ``|M|``)."""
    A = rng.normal(size=(n, n))
    A -= (np.max(np.real(np.linalg.eigvals(A))) + 0.3) * np.eye(n)
    w = rng.uniform(0.5, 3.0)
    N = n + 3
    M = np.zeros((N, N))
    M[:n, :n] = A
    M[:n, n] = rng.normal(size=n)
    M[:n, n + 1] = rng.normal(size=n)
    M[n + 1, n + 2], M[n + 2, n + 1] = w, -w
    D = np.ones(N)
    D[:n] = np.exp(rng.uniform(0, np.log(scale_spread), size=n))
    M = (M * D[:, None]) / D[None, :]
    row = rng.normal(size=N)
    row[n:] = 0.0
    return Mode("m", M, (Guard(row, "g"),), (), np.zeros((0, N)))


@pytest.mark.parametrize("spread", [1.0, 1e4])
def test_series_matches_expm(spread: float) -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        mode = _random_mode(rng, int(rng.integers(2, 6)), spread)
        info = mode_info(mode)
        taus = np.linspace(0.0, info.series_reach, 7)
        E = info.series.matrices(taus)
        # Compare in balanced coordinates (D^-1 E D): the units of the states differ, and
        # expm of the balanced matrix is the accurate reference (normwise).
        B, (d, _) = scipy.linalg.matrix_balance(mode.M, permute=False, separate=True)
        for tau, Et in zip(taus, E, strict=True):
            ref = scipy.linalg.expm(B * tau)
            got = Et * d[None, :] / d[:, None]
            assert np.max(np.abs(got - ref)) <= 1e-13 * np.max(np.abs(ref))


def test_series_of_an_oscillator_with_mixed_units() -> None:
    """``x'' = -w^2 x``: ``|M| = w^2`` but the balanced norm is ``w``; the series stays exact."""
    w = 1e3
    M = np.array([[0.0, 1.0], [-w * w, 0.0]])
    assert w <= balanced_norm(M) <= 2 * w  # balancing scales by powers of two
    ser = Series(M, 0.5 / w)
    for tau in np.linspace(0, 0.5 / w, 5):
        c, s = np.cos(w * tau), np.sin(w * tau)
        exact = np.array([[c, s / w], [-w * s, c]])
        assert np.allclose(ser.matrices(np.array([tau]))[0], exact, rtol=1e-15, atol=1e-15 * w)


def _reference_root(M, row, z, h, offset):
    g = lambda tau: float(row @ scipy.linalg.expm(M * tau) @ z) - offset  # noqa: E731
    return brentq(g, 0.0, h, xtol=1e-16, rtol=4 * EPS)


@pytest.mark.parametrize("spread", [1.0, 1e3])
def test_series_refinement_matches_expm_brentq(spread: float) -> None:
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(60):
        n = int(rng.integers(2, 5))
        mode = _random_mode(rng, n, spread)
        flow = ModeFlow(mode, 10.0)
        assert flow.series is not None
        h = flow.h
        z = np.concatenate([rng.normal(size=n), [1.0, 0.3, 0.9]])
        row = mode.guards[0].row
        taus = np.linspace(0, h, 41)
        g = np.array([row @ scipy.linalg.expm(mode.M * t) @ z for t in taus])
        if np.any(np.diff(np.sign(np.diff(g)))):
            continue  # keep monotone steps: one root, unambiguous
        offset = float(g[int(rng.integers(5, 36))])  # a crossing inside the step
        z_end = scipy.linalg.expm(mode.M * h) @ z
        s0 = float(np.sign(g[0] - offset))
        hit = events._first_crossing(flow, 0, z, 2.0, h, s0, {1, -1}, offset, z_end)
        assert hit is not None
        ref = _reference_root(mode.M, row, z, h, offset)
        assert abs(hit.t - (2.0 + ref)) <= 1e-12
        assert hit.direction == -s0
        z_ref = scipy.linalg.expm(mode.M * (hit.t - 2.0)) @ z
        assert np.allclose(hit.z, z_ref, rtol=1e-12, atol=1e-12 * np.abs(z).max())
        # The state returned is on the post-crossing side (or exactly on the guard).
        v = float(row @ hit.z) - offset
        assert v == 0.0 or np.sign(v) == hit.direction
        checked += 1
    assert checked >= 20


def _entry_signs_loop(M, rows, z, t):
    """The entry rule written out guard by guard, derivative by derivative."""
    n_g, N = rows.shape
    signs, at_zero = np.zeros(n_g), np.zeros(n_g, dtype=bool)
    for i in range(n_g):
        d, sc = [], []
        v, va = z.copy(), np.abs(z)
        for _ in range(N + 1):
            d.append(rows[i] @ v)
            sc.append(np.abs(rows[i]) @ va)
            v, va = M @ v, np.abs(M) @ va
        tol = [64 * EPS * s for s in sc]
        tol[0] += abs(d[1]) * 1e-13 * max(1.0, abs(t))
        if abs(d[0]) > tol[0]:
            signs[i] = np.sign(d[0])
            continue
        at_zero[i] = True
        for k in range(1, N + 1):
            if abs(d[k]) > tol[k]:
                signs[i] = np.sign(d[k])
                break
    return signs, at_zero


def test_entry_signs_match_the_plain_rule() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(2, 5))
        N = n + 3
        M = np.zeros((N, N))
        M[:n, :] = rng.normal(size=(n, N)) * (rng.random((n, N)) < 0.6)
        M[n + 1, n + 2], M[n + 2, n + 1] = 2.0, -2.0
        z = np.concatenate([rng.normal(size=n), [1.0, 0.0, 1.0]])
        rows = rng.normal(size=(4, N)) * (rng.random((4, N)) < 0.5)
        # Two guards at zero on entry: one with a zero slope too.
        rows[1] -= (rows[1] @ z) / z[n] * np.eye(N)[n]
        rows[2] = np.eye(N)[0] * z[1] - np.eye(N)[1] * z[0] if n > 1 else rows[2]
        mode = Mode("m", M, tuple(Guard(r, f"g{i}") for i, r in enumerate(rows)), (),
                    np.zeros((0, N)))
        flow = ModeFlow(mode, 1.0)
        s, a = events.entry_signs(flow, z, 0.7)
        s_ref, a_ref = _entry_signs_loop(M, rows, z, 0.7)
        assert np.array_equal(s, s_ref) and np.array_equal(a, a_ref)


@pytest.mark.parametrize(("model", "params"), [
    ("models/driveline.yaml", {"f": 3.0}),
    ("models/driveline.yaml", {"f": 12.0}),
    ("tests/models/coulomb_oscillator.yaml", {"f": 1.2}),
])
def test_orbit_metrics_match_dense_references(model: str, params: dict) -> None:
    hm = pwsys.load(ROOT / model).instantiate(params)
    orbit = steady_state(hm)
    assert orbit.converged
    run = pwsys.simulate(hm, orbit.t0 + orbit.period, t0=orbit.t0, x0=orbit.x0,
                         mode=orbit.mode0, t_out=np.array([orbit.t0 + orbit.period]))
    stats = segment_stats(hm, run.segments, orbit.t0, orbit.t0 + orbit.period)
    ref = reference_stats(hm, run.segments, orbit.t0, orbit.t0 + orbit.period)
    for name, (mx, mn, mean, rms) in ref.items():
        st = stats[name]
        scale = max(abs(mx), abs(mn), 1e-300)
        for got, want in ((st.max, mx), (st.min, mn), (st.mean, mean), (st.rms, rms)):
            assert abs(got - want) <= 1e-9 * scale, (name, got, want)
        # Polished extrema are attained values: never beyond the reference's searches
        # by more than rounding.
        assert st.max >= mx - 1e-12 * scale and st.min <= mn + 1e-12 * scale


class _Keep(Observer):
    def __init__(self) -> None:
        self.y: list[np.ndarray] = []

    def on_samples(self, mode, t, x, y) -> None:
        self.y.append(y)


def test_outputs_on_first_read_equal_eager_outputs() -> None:
    hm = pwsys.load(ROOT / "models" / "driveline.yaml").instantiate({"f": 7.0})
    lazy = pwsys.simulate(hm, 1.0, dt_out=1e-3)
    keep = _Keep()
    eager = pwsys.simulate(hm, 1.0, dt_out=1e-3, observer=keep)
    assert np.array_equal(lazy.y, eager.y)
    assert np.array_equal(np.vstack(keep.y), eager.y)
    back = pickle.loads(pickle.dumps(pwsys.simulate(hm, 0.5, dt_out=1e-2)))
    assert back.y.shape == (len(back.t), len(hm.output_names))
    assert np.array_equal(back["energy"], pwsys.simulate(hm, 0.5, dt_out=1e-2)["energy"])


def test_flow_cache_follows_the_mode_matrix() -> None:
    hm = pwsys.load(ROOT / "models" / "driveline.yaml").instantiate({"f": 7.0})
    mode = hm.modes[1]
    a = mode_flow(mode, 0.01)
    assert mode_flow(mode, 0.01) is a
    assert mode_flow(mode, 1.0) is mode_flow(mode, 2.0)  # same step (bounded by rho)
    mode.M[1, 2] *= 1.5  # changed in place: the cache must not serve the old flow
    b = mode_flow(mode, 0.01)
    assert b is not a
    ref = scipy.linalg.expm(mode.M * b.h)
    assert np.max(np.abs(b.powers[0] - ref)) <= 1e-13 * np.max(np.abs(ref))


def test_search_step_bound_is_the_run_span_over_64() -> None:
    """SimOptions.h_max: the default bound is (t_end - t0) / 64 from the run's start,
    also for a mode first entered late in the run (one flow per mode and run span)."""
    hm = pwsys.load(ROOT / "models" / "driveline.yaml").instantiate({"f": 7.0})
    t0, t_end = 0.3, 0.3 + 1 / 7.0  # short: the span, not the spectrum, bounds the step
    traj = pwsys.simulate(hm, t_end, t0=t0, dt_out=1e-2)
    late = {tr.target for tr in traj.transitions if tr.t > t0 + 0.02}
    assert late  # some mode is entered well after the start
    for m, mode in enumerate(hm.modes):
        info = mode_info(mode)
        if m not in {seg.mode for seg in traj.segments}:
            continue
        expected = min((t_end - t0) / 64.0, 0.5 / np.max(np.abs(np.linalg.eigvals(mode.M))))
        assert len(info.flows) == 1
        (h,) = info.flows
        assert h == pytest.approx(expected, rel=1e-12)
