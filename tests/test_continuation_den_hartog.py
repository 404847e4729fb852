"""Continuation of Den Hartog's oscillator to the onset of stops, against the closed form.

The undamped Coulomb oscillator (``tests/models/coulomb_oscillator.yaml`` with
``c = 0``, ``m = 1``, ``k = 100``, ``P0 = 5``: ``omega_n = 10`` rad/s)::

    m x'' + k x = P0 cos(omega t) - F sign(x'),   beta = omega / omega_n,  r = F / P0,

sticking when ``x' = 0`` and ``|P0 cos(omega t) - k x| <= F``.

**The non-stop solution** (Den Hartog, "Forced vibrations with combined Coulomb and
viscous friction", Trans. ASME APM 53 (1931) 107-115, with its viscous damping set to
zero). It is symmetric, ``x(t + T/2) = -x(t)``, and slips twice per period without
sticking: ``x' > 0`` for ``omega t`` in ``(phi, phi + pi)`` from ``x = -X`` to ``x = X``.
On that half period ``x = -F/k + A cos(omega_n t') + B sin(omega_n t')
+ x_p cos(omega t)`` (``t'`` from the turning point, ``x_p = P0 / (k (1 - beta^2))``);
the four conditions ``x = -X, x' = 0`` at its start and ``x = X, x' = 0`` at its end give
``A = F/k``, ``B = beta U F/k``, ``x_p sin(phi) = U F/k``, ``X = -x_p cos(phi)``, so::

    X k / P0 = sqrt(V0^2 - (r U)^2),   V0 = 1 / |1 - beta^2|,
    U(beta) = sin(pi/beta) / (beta (1 + cos(pi/beta))) = tan(pi / (2 beta)) / beta.

**The onset of stops** (Den Hartog's boundary of non-stop motion, derived here from
the solution above). At the turning point ``x = -X`` the spring and the force push
with ``P0 cos(phi) + k X = k beta^2 X`` (for ``beta`` below and above 1 alike); the mass
slips on without a stop iff that exceeds ``F``: ``beta^2 X k / P0 > r``. Stops (a stick
phase at each turning point, two per period) begin on the boundary::

    r_b(beta) = beta^2 V0 / sqrt(1 + beta^4 U^2)   (r_b^2 = V0^2 / (U^2 + beta^-4)),

``pi/4`` at ``beta -> 1``, ``1/sqrt(1 + pi^2/4) = 0.537`` at ``beta -> inf``; at
``beta = 2``: ``U = 1/2``, ``V0 = 1/3``, ``r_b = 4 / (3 sqrt 5)``. On it the stick phase
has zero length and both of its transitions cross their guards transversally (the
crossing ``v = 0`` at rate ``2F/m`` in modulus, the release at rate ``-P0 omega sin(phi) != 0``):
a vanishing segment, not a grazing. Beyond it the stick time grows linearly in
``r - r_b``.

**Validity: beta > 1/2, beta != 1.** There the velocity of the closed-form half period
is one-signed for every ``r < r_b`` (checked on a grid of beta in (0.5, 10], r/r_b in
[0.01, 0.99999]). At ``beta = 1`` there is no steady state for ``r < pi/4`` (the
response grows by ``(P0 - 4F/pi) pi / (2k)`` each half cycle, see
``test_honest_edges.py``). Below ``beta = 1/2`` the jerk at the turning point on the
boundary, ``-P0 omega sin(phi)``, has the wrong sign (``U (1 - beta^2) > 0``): the
velocity comes back to zero inside the half period before ``r_b`` is reached, and
the stops begin at a smaller ``r``, in mid-stroke (e.g. ``r = 0.241535`` against
``r_b = 0.250580`` at ``beta = 0.45``, from the closed-form velocity; pwsys finds it
there too). For the low-frequency and stick-slip motions see also Hong & Liu (J. Sound
Vib. 2000) and Csernák & Stépán (J. Sound Vib. 2006); the limits stated here were
derived and checked for this test, not taken from them.

Checked independently (scipy ``solve_ivp``, DOP853, rtol 1e-13, with its own event
handling, not pwsys): from the closed-form turning point one period returns to it
within 6e-14 relative for beta in 0.6 .. 3, with one reversal at half period; the
attracting motion slips without stops at ``r = 0.999 r_b`` and sticks twice per period
at ``r = 1.001 r_b``; the stick time of the stick-slip orbit at ``r/r_b - 1 = 1e-5,
2e-5, 4e-5``, extrapolated to zero, vanishes at ``r/r_b - 1 = -7e-13`` (beta = 0.8) and
``-2e-13`` (beta = 2); the Floquet multipliers of the non-stop orbit at
``r = r_b (1 - 1e-12)``, by central differences of that integrator's period map
(extrapolated in the difference step, to about 2e-8), are ``0`` and ``0.3740580`` at
``r = 1/2``, ``beta = 0.5849749`` and both below ``6e-8`` at ``beta = 2``.

What pwsys gives (measured with ``tol=1e-12``): the non-stop amplitude of steady states
and of branch points within 3e-12 relative of the closed form, the onset of stops a
single ``vanishing_segment`` (detail ``stick``) within 7e-13 relative of ``r_b``, once
in ``F`` at ``beta = 2`` and once in ``f`` at ``F/P0 = 1/2``, with the multipliers above
(``0.37405800529``; ``1e-13`` at ``beta = 2``). The bounds below allow a few times the
amplitude and onset figures, and the reference's accuracy for the multipliers.
"""

from __future__ import annotations

import math

import pytest
from helpers import TESTS

import pwsys

OSCILLATOR = TESTS / "models" / "coulomb_oscillator.yaml"
M, K, P0 = 1.0, 100.0, 5.0
UNDAMPED = {"c": 0.0, "P0": P0, "k": K, "m": M}  # F or f is set per test
OMEGA_N = math.sqrt(K / M)
TOL = 1e-12  # periodicity tolerance of every orbit (the default 1e-10 is absolute-like
# for these centimetre amplitudes: it left up to 6e-10 relative in X)
AMPLITUDE_RTOL = 1e-11  # measured: at most 2.6e-12
ONSET_RTOL = 1e-11  # measured: at most 6.6e-13
MULTIPLIER_ATOL = 1e-6  # of the independent finite-difference multipliers (their accuracy)
NON_STOP = ("slip_neg->slip_pos", "slip_pos->slip_neg")


def u_of(beta: float) -> float:
    """Den Hartog's U, as ``tan(pi / (2 beta)) / beta`` (``1 + cos(pi/beta)`` cancels near
    beta = 1)."""
    return math.tan(math.pi / (2.0 * beta)) / beta


def amplitude(beta: float, r: float) -> float:
    """Den Hartog's non-stop amplitude X (m) at ``beta`` and ``r = F/P0``."""
    v0 = 1.0 / abs(1.0 - beta * beta)
    return P0 / K * math.sqrt(v0 * v0 - (r * u_of(beta)) ** 2)


def r_boundary(beta: float) -> float:
    """The ``F/P0`` beyond which the non-stop solution would need a stop."""
    v0 = 1.0 / abs(1.0 - beta * beta)
    return beta * beta * v0 / math.sqrt(1.0 + beta**4 * u_of(beta) ** 2)


def beta_boundary(r: float, lo: float, hi: float) -> float:
    """The beta in ``[lo, hi]`` (where ``r_boundary`` is monotonic) with ``r_boundary = r``."""
    f_lo = r_boundary(lo) - r
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        f_mid = r_boundary(mid) - r
        if (f_mid < 0) == (f_lo < 0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
        if hi - lo <= 1e-16 * hi:
            break
    return 0.5 * (lo + hi)


def f_of(beta: float) -> float:
    """Forcing frequency (Hz) of ``beta``."""
    return beta * OMEGA_N / (2.0 * math.pi)


def beta_of(f: float) -> float:
    return 2.0 * math.pi * f / OMEGA_N


def is_non_stop(point) -> bool:
    return tuple(sorted(point.sequence)) == NON_STOP


def has_stops(point) -> bool:
    return any("stick" in name for name in point.sequence)


@pytest.fixture(scope="module")
def model():
    return pwsys.load(OSCILLATOR)


@pytest.fixture(scope="module")
def in_friction(model):
    """beta = 2, F from 1 (r = 0.2) to 3.5 (r = 0.7): the onset at F = 20 / (3 sqrt 5)."""
    return pwsys.continuation(model, "F", 1.0, 3.5, params={**UNDAMPED, "f": f_of(2.0)},
                              tol=TOL)


@pytest.fixture(scope="module")
def in_frequency(model):
    """F/P0 = 1/2 (test_honest_edges' UNDAMPED), beta from 0.9 down to 0.52."""
    return pwsys.continuation(model, "f", f_of(0.52), f_of(0.9), start=f_of(0.9),
                              params={**UNDAMPED, "F": 0.5 * P0}, tol=TOL)


def test_the_closed_form_at_beta_2() -> None:
    for beta in (0.6, 0.8, 1.5, 3.0):
        s = math.pi / beta
        assert u_of(beta) == pytest.approx(math.sin(s) / (beta * (1 + math.cos(s))), rel=1e-13)
    assert r_boundary(2.0) == pytest.approx(4.0 / (3.0 * math.sqrt(5.0)), rel=1e-15)
    assert amplitude(2.0, 0.2) == pytest.approx(P0 / K * math.sqrt(1 / 9 - 0.01), rel=1e-15)
    # The limits of the boundary: pi/4 at resonance, 1/sqrt(1 + pi^2/4) far above it.
    assert r_boundary(1.0 + 1e-7) == pytest.approx(math.pi / 4, rel=1e-6)
    assert r_boundary(1e4) == pytest.approx(1 / math.sqrt(1 + math.pi**2 / 4), rel=1e-6)


@pytest.mark.parametrize("beta", [0.6, 0.8, 1.5, 2.0, 3.0])
def test_steady_states_have_den_hartogs_amplitude(model, beta) -> None:
    for frac in (0.3, 0.9):
        r = frac * r_boundary(beta)
        orbit = pwsys.steady_state(model, params={**UNDAMPED, "F": r * P0, "f": f_of(beta)},
                                   tol=TOL)
        assert orbit.converged and orbit.stable and orbit.periods == 1
        assert tuple(sorted(orbit.sequence)) == NON_STOP
        X = amplitude(beta, r)
        assert abs(orbit.outputs["x"].max - X) <= AMPLITUDE_RTOL * X
        assert abs(orbit.outputs["x"].min + X) <= AMPLITUDE_RTOL * X  # symmetric


def _check_branch(result, r_of, beta_at, onset, smaller_is_non_stop: bool,
                  multiplier: float) -> None:
    """The branch: Den Hartog's amplitude on the non-stop side of ``onset``, stops on the
    other, and one vanishing segment at ``onset``."""
    points = result.branches[0].points
    non_stop = [p for p in points if (p.value < onset) == smaller_is_non_stop]
    stops = [p for p in points if (p.value < onset) != smaller_is_non_stop]
    assert len(non_stop) >= 10 and len(stops) >= 3
    for p in non_stop:
        assert is_non_stop(p), (p.value, p.sequence)
        X = amplitude(beta_at(p.value), r_of(p.value))
        assert abs(p.outputs["x"]["max"] - X) <= AMPLITUDE_RTOL * X, (p.value, X)
        assert p.stable
    for p in stops:  # a stop at each turning point: two per period
        assert has_stops(p) and len(p.sequence) == 4, (p.value, p.sequence)
        assert p.stable
    assert [s.type for s in result.special_points] == ["vanishing_segment"]
    onset_point = result.special_points[0]
    assert onset_point.detail == "stick"
    assert abs(onset_point.value - onset) <= ONSET_RTOL * onset
    # It lies between the points index - 1 and index, where the sequence changes.
    a, b = points[onset_point.index - 1], points[onset_point.index]
    assert min(a.value, b.value) < onset_point.value < max(a.value, b.value)
    assert is_non_stop(a) != is_non_stop(b)
    # Its orbit is the non-stop orbit on the boundary: amplitude F / (k beta^2).
    X = amplitude(beta_at(onset), r_of(onset))
    assert X == pytest.approx(r_of(onset) * P0 / (K * beta_at(onset) ** 2), rel=1e-13)
    assert abs(onset_point.outputs["x"]["max"] - X) <= AMPLITUDE_RTOL * X
    assert onset_point.stable
    # Its multipliers: 0 (the slip after the turn starts with zero acceleration, so the
    # saltation at v = 0, diag(1, a+/a-), is singular) and the independent figure.
    mu = sorted(abs(complex(*m)) for m in onset_point.floquet_multipliers)
    assert len(mu) == 2 and mu[0] <= 1e-9
    assert abs(mu[1] - multiplier) <= MULTIPLIER_ATOL, mu


def test_continuation_in_friction_finds_the_onset_of_stops(in_friction) -> None:
    onset = r_boundary(2.0) * P0  # F = 2.98142397
    _check_branch(in_friction, r_of=lambda F: F / P0, beta_at=lambda F: 2.0, onset=onset,
                  smaller_is_non_stop=True, multiplier=0.0)


def test_continuation_in_frequency_finds_the_onset_of_stops(in_frequency) -> None:
    onset = f_of(beta_boundary(0.5, 0.55, 0.6))  # beta = 0.58497494
    _check_branch(in_frequency, r_of=lambda f: 0.5, beta_at=beta_of, onset=onset,
                  smaller_is_non_stop=False, multiplier=0.3740580)
