"""The exact per-mode flow against closed forms where naive integration struggles.

* resonance: x'' + w^2 x = F cos(w t) from rest has x = F t sin(w t) / (2 w)
  (the augmented matrix is defective: a Jordan block);
* a singular A: the double integrator x'' = a gives x = x0 + v0 t + a t^2 / 2;
* a stiff, heavily damped mode next to a slow one.
"""

from __future__ import annotations

import numpy as np

import pwsys

RESONANCE = """
model: resonance
parameters: {w: 3.0, F: 2.0}
states: {x: , v: }
inputs: {u: F*cos(w*t)}
flow: {x: v, v: u - w**2*x}
modes: {run: {terminal: true}}
initial: {mode: run}
"""

DOUBLE_INTEGRATOR = """
model: double_integrator
parameters: {a: -9.81, x0: 10, v0: 3}
states: {x: , v: }
flow: {x: v, v: a}
modes: {run: {terminal: true}}
initial: {mode: run, state: {x: x0, v: v0}}
"""

STIFF = """
model: stiff
parameters: {lam: 1.0e5, w: 2.0}
states: {x: , y: }
inputs: {u: sin(w*t)}
flow: {x: -lam*(x - u), y: x}
modes: {run: {terminal: true}}
initial: {mode: run}
"""


def test_resonance_secular_growth() -> None:
    run = pwsys.simulate(pwsys.loads(RESONANCE), 50.0, dt_out=0.01)
    w, F = 3.0, 2.0
    t = run.t
    exact = F * t * np.sin(w * t) / (2 * w)
    exact_v = F * (np.sin(w * t) + w * t * np.cos(w * t)) / (2 * w)
    scale = np.max(np.abs(exact))
    assert np.max(np.abs(run["x"] - exact)) < 1e-11 * scale
    assert np.max(np.abs(run["v"] - exact_v)) < 1e-11 * np.max(np.abs(exact_v))


def test_singular_double_integrator() -> None:
    run = pwsys.simulate(pwsys.loads(DOUBLE_INTEGRATOR), 4.0, dt_out=0.001)
    t = run.t
    assert np.allclose(run["x"], 10 + 3 * t - 9.81 * t**2 / 2, rtol=0, atol=1e-12)
    assert np.allclose(run["v"], 3 - 9.81 * t, rtol=0, atol=1e-12)


def test_stiff_mode_is_exact() -> None:
    lam, w = 1.0e5, 2.0
    run = pwsys.simulate(pwsys.loads(STIFF), 3.0, dt_out=0.001)
    t = run.t
    # x' = -lam (x - sin wt), x(0) = 0: closed form by variation of constants.
    a = lam / (lam**2 + w**2)
    x = a * (lam * np.sin(w * t) - w * np.cos(w * t)) + a * w * np.exp(-lam * t)
    y = a * (lam * (1 - np.cos(w * t)) / w - np.sin(w * t)) + a * w * (1 - np.exp(-lam * t)) / lam
    assert np.max(np.abs(run["x"] - x)) < 1e-12
    assert np.max(np.abs(run["y"] - y)) < 1e-12


def test_samples_at_requested_times_and_shapes() -> None:
    model = pwsys.loads(RESONANCE)
    times = np.array([0.0, 0.1, 0.25, 1.0, 2.5])
    run = pwsys.simulate(model, 2.5, t_out=times)
    assert np.array_equal(run.t, times)
    assert run.x.shape == (5, 2) and run.mode.shape == (5,)
    exact = 2.0 * times * np.sin(3 * times) / 6
    assert np.allclose(run["x"], exact, atol=1e-13)


def test_series_matches_scipy_expm_on_badly_scaled_matrices() -> None:
    """The Taylor series (its powers built by doubling) is expm to rounding within its
    reach, for matrices of any size and with mixed units (diagonal similarity 1e+-3)."""
    import scipy.linalg

    from pwsys.core.flow import SERIES_REACH, THETA, Series, balanced_norm

    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(200):
        n = int(rng.integers(2, 9))
        D = np.diag(10.0 ** rng.uniform(-3, 3, n))
        M = D @ rng.normal(size=(n, n)) @ np.linalg.inv(D) * 10.0 ** rng.uniform(-3, 9)
        rho = float(np.max(np.abs(np.linalg.eigvals(M))))
        reach = min(THETA / rho, SERIES_REACH / balanced_norm(M))
        ser = Series(M, reach)
        for t in (reach, 0.37 * reach):
            ref = scipy.linalg.expm(M * t)
            got = ser.matrices(np.array([t]))[0]
            worst = max(worst, float(np.abs(got - ref).max() / max(np.abs(ref).max(), 1.0)))
    assert worst <= 1e-13
