"""Pieces of the compiled kernel against independent references.

* the Newton step (pivoted elimination, least squares when ill conditioned)
  against ``numpy.linalg.lstsq``, on well-conditioned and rank-deficient systems;
* the signals as sparse terms ``c z[a] z[b]`` against the dense rows and forms;
* the Floquet stability of a chunk (one batched eigenvalue call per active set)
  against ``numpy.linalg.eigvals`` point by point;
* the orbit metrics of every state and output (extrema from the local extrema
  of the samples, polished on the signal's Taylor polynomial) against the
  dense reference of ``tests/exact_work.py``, across the driveline's regimes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from exact_work import reference_stats
from hypothesis import given, settings
from hypothesis import strategies as st

import pwsys
from pwsys.analysis.compiled_sweep import _stable
from pwsys.analysis.periodic import steady_state
from pwsys.core import kernel
from pwsys.core.engine import simulate

ROOT = Path(__file__).resolve().parents[1]


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 7), seed=st.integers(0, 2**31 - 1))
def test_newton_step_solves_well_conditioned_systems(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) + 3 * np.eye(n)
    r = rng.normal(size=n)
    got = kernel._newton_step(A, r)
    want = np.linalg.solve(A, r)
    assert np.allclose(got, want, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("n,rank", [(2, 1), (4, 3), (4, 2), (6, 4)])
def test_newton_step_is_least_squares_when_rank_deficient(n: int, rank: int) -> None:
    # A held state makes the periodicity system singular: the reference path takes the
    # minimum-norm least-squares step, and so must the kernel.
    rng = np.random.default_rng(n * 10 + rank)
    U = rng.normal(size=(n, rank))
    V = rng.normal(size=(rank, n))
    A = U @ V
    r = rng.normal(size=n)
    want = np.linalg.lstsq(A, r, rcond=np.finfo(float).eps * n)[0]
    assert np.allclose(kernel._newton_step(A, r), want, rtol=1e-8, atol=1e-10)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_sparse_signal_terms_equal_the_dense_forms(seed: int) -> None:
    rng = np.random.default_rng(seed)
    nm, n, N, n_sig = 2, 3, 6, 7
    kind = np.zeros((nm, n_sig), dtype=np.int64)
    kind[:, 5:] = 1
    rows = np.zeros((nm, n_sig, N))
    quads = np.zeros((nm, n_sig, N, N))
    for m in range(nm):
        rows[m, :n, :n] = np.eye(n)
        rows[m, n:5] = rng.normal(size=(5 - n, N)) * (rng.random((5 - n, N)) < 0.5)
        for i in (5, 6):
            Q = rng.normal(size=(N, N)) * (rng.random((N, N)) < 0.4)
            quads[m, i] = (Q + Q.T) / 2
    ptr, ta, tb, tc = kernel._signal_terms(rows, quads, kind, n)
    for _ in range(5):
        z = rng.normal(size=N)
        z[n] = 1.0  # the generator's constant state
        for m in range(nm):
            for i in range(n_sig):
                lo, hi = ptr[m, i], ptr[m, i + 1]
                got = float(np.sum(tc[lo:hi] * z[ta[lo:hi]] * z[tb[lo:hi]]))
                want = rows[m, i] @ z if kind[m, i] == 0 else z @ quads[m, i] @ z
                assert got == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_chunk_stability_equals_pointwise_eigenvalues() -> None:
    rng = np.random.default_rng(7)
    K, n = 10, 4
    jac = rng.normal(size=(K, n, n)) * 0.6
    act = np.ones((K, n), dtype=bool)
    act[3:6, 0] = False  # a second active set (a held state in some orbits)
    act[7] = False  # nothing active
    jac[9, 1, 2] = np.nan  # a broken map has no multipliers: not stable
    got = _stable(jac, act)
    assert not got[9]
    for k in range(K - 1):
        idx = np.flatnonzero(act[k])
        want = bool(np.all(np.abs(np.linalg.eigvals(jac[k][np.ix_(idx, idx)])) < 1.0)) \
            if idx.size else True
        assert got[k] == want


@pytest.mark.parametrize("f", [2.6, 5.3, 19.0])  # stick-slip with a touching zero, two slips, stick
def test_kernel_metrics_of_every_signal_match_the_dense_reference(f: float) -> None:
    hm = pwsys.load(ROOT / "models" / "driveline.yaml").instantiate({"f": f})
    orbit = steady_state(hm, engine="compiled")
    assert orbit.engine == "compiled" and orbit.converged
    run = simulate(hm, orbit.t0 + orbit.period, t0=orbit.t0, x0=orbit.x0, mode=orbit.mode0,
                   t_out=np.array([orbit.t0 + orbit.period]))
    ref = reference_stats(hm, run.segments, orbit.t0, orbit.t0 + orbit.period)
    for key, got in orbit.outputs.items():
        mx, mn, mean, rms = ref[key]
        size = 1 + max(abs(mx), abs(mn))
        for stat, want in (("max", mx), ("min", mn), ("mean", mean), ("rms", rms)):
            assert abs(getattr(got, stat) - want) <= 1e-9 * size, (key, stat)
