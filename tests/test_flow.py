"""The exact per-mode flow against closed forms where naive integration struggles.

* resonance: x'' + w^2 x = F cos(w t) from rest has x = F t sin(w t) / (2 w)
  (the augmented matrix is defective: a Jordan block);
* a singular A: the double integrator x'' = a gives x = x0 + v0 t + a t^2 / 2;
* a stiff, heavily damped mode next to a slow one (variation of constants);
* random matrices with mixed units (diagonal similarity 1e+-3, spectral radii
  from 1e-3 to 1e3) against ``scipy.linalg.expm`` of the matrix written here;
* sample times: explicit ``t_out``, the uniform grid keeps its last point at
  ``t_end`` (``0.1 * 3 > 0.3``), shapes of the trajectory's arrays.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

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
    assert np.max(np.abs(run["x"] - exact)) < 1e-11 * np.max(np.abs(exact))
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
    assert run.x.shape == (5, 2) and run.mode.shape == (5,) and run.y.shape[0] == 5
    assert run.state_names == ("x", "v") and run.mode_name_at_samples() == ["run"] * 5
    exact = 2.0 * times * np.sin(3 * times) / 6
    assert np.allclose(run["x"], exact, atol=1e-13)
    assert np.array_equal(run["t"], times)
    with pytest.raises(KeyError, match="no state or output 'nope'"):
        run["nope"]


@pytest.mark.parametrize("t_out", [np.array([0.5, 0.2]), np.array([-1.0, 1.0]),
                                   np.array([0.0, 3.0])])
def test_unsorted_or_outside_sample_times_are_refused(t_out) -> None:
    with pytest.raises(ValueError, match="t_out"):
        pwsys.simulate(pwsys.loads(RESONANCE), 2.5, t_out=t_out)


@pytest.mark.parametrize(("t_end", "dt"), [(0.3, 0.1), (0.7, 0.1), (2.9, 0.1), (1.0, 1 / 3)])
def test_last_sample_at_t_end_is_kept(t_end: float, dt: float) -> None:
    run = pwsys.simulate(pwsys.loads(RESONANCE), t_end, dt_out=dt)
    assert run.t[-1] == t_end and len(run.t) == round(t_end / dt) + 1
    assert np.all(np.diff(run.t) > 0)


def _matrix_model(n: int) -> pwsys.CompiledModel:
    """x' = A x with every entry of A a parameter (one terminal mode)."""
    return pwsys.build({
        "model": f"linear_{n}",
        "parameters": {f"a{i}_{j}": 0.0 for i in range(n) for j in range(n)},
        "states": {f"x{i}": None for i in range(n)},
        "flow": {f"x{i}": " + ".join(f"a{i}_{j}*x{j}" for j in range(n)) for i in range(n)},
        "modes": {"run": {"terminal": True}},
        "initial": {"mode": "run"},
    })


MATRIX_MODELS = {n: _matrix_model(n) for n in (2, 4, 6)}


@settings(max_examples=30)
@given(n=st.sampled_from([2, 4, 6]), seed=st.integers(0, 2**32 - 1),
       log_rho=st.floats(-3.0, 3.0))
def test_flow_of_badly_scaled_matrices_is_expm(n: int, seed: int, log_rho: float) -> None:
    """Mixed units (states scaled by 1e-3..1e3) and any speed: the run's end state is
    ``expm(A t) x0`` to rounding, in the coordinates the matrix was balanced in."""
    rng = np.random.default_rng(seed)
    d = 10.0 ** rng.uniform(-3, 3, n)
    B = rng.normal(size=(n, n))
    B -= (np.max(np.real(np.linalg.eigvals(B))) + 0.3) * np.eye(n)  # stable, so expm is tame
    B *= 10.0**log_rho / np.max(np.abs(np.linalg.eigvals(B)))
    A = np.diag(d) @ B @ np.diag(1 / d)
    x0 = d * rng.normal(size=n)
    t_end = 7.3 / 10.0**log_rho  # a few time constants of the fastest mode, many steps
    params = {f"a{i}_{j}": float(A[i, j]) for i in range(n) for j in range(n)}
    run = pwsys.simulate(MATRIX_MODELS[n], t_end, params=params, x0=x0,
                         t_out=np.array([0.37 * t_end, t_end]))
    assert run.completed
    for t, x in zip(run.t, run.x, strict=True):
        ref = scipy.linalg.expm(A * t) @ x0
        # Normwise in the balanced coordinates y = x / d (where B is of order one).
        assert np.max(np.abs((x - ref) / d)) <= 1e-11 * max(1.0, np.max(np.abs(x0 / d)))
