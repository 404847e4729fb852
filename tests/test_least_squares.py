"""Newton's linear solve on a singular or ill-conditioned system: the minimum-norm
least-squares step, against LAPACK (numpy's ``lstsq``) as the independent reference."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pwsys.core.kernel.linalg import EPS, least_squares, solve


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 8), rank=st.integers(0, 8), scale=st.floats(-3, 3),
       seed=st.integers(0, 2**31 - 1))
def test_minimum_norm_least_squares_matches_lapack(n, rank, scale, seed):
    rng = np.random.default_rng(seed)
    rank = min(rank, n)
    A = rng.normal(size=(n, rank)) @ rng.normal(size=(rank, n)) if rank else np.zeros((n, n))
    A *= 10.0**scale
    r = rng.normal(size=n)
    ref = np.linalg.lstsq(A, r, rcond=EPS * n)[0]
    x = least_squares(A, r, EPS * n)
    assert np.linalg.norm(x - ref) <= 1e-9 * (1.0 + np.linalg.norm(ref))


def test_solve_takes_the_least_squares_step_on_a_held_direction():
    # A state that no mode moves gives a zero row and column in J - I.
    A = np.array([[2.0, 1.0, 0.0], [1.0, 3.0, 0.0], [0.0, 0.0, 0.0]])
    r = np.array([1.0, 2.0, 5.0])
    x = solve(A, r)
    np.testing.assert_allclose(x, np.linalg.lstsq(A, r, rcond=None)[0], atol=1e-14)
    assert x[2] == 0.0


def test_solve_is_gaussian_elimination_on_a_regular_system():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 6)) + 6 * np.eye(6)
    r = rng.normal(size=6)
    np.testing.assert_allclose(solve(A, r), np.linalg.solve(A, r), rtol=1e-13)
