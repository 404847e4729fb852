"""Special points followed in two parameters, against the closed form.

The impact oscillator's non-impacting orbit grazes the stop where its linear
amplitude equals the gap: ``A = d sqrt((k - m w^2)^2 + (c w)^2)``, a curve in the
(omega, A) plane that tracking must follow point by point.
"""

from pathlib import Path

import numpy as np
import pytest

import pwsys

MODELS = Path(__file__).resolve().parents[1] / "models"


def test_the_grazing_curve_of_the_impact_oscillator_is_the_closed_form():
    model = pwsys.load(MODELS / "impact.yaml")
    result = pwsys.track(model, "grazing", "omega", 0.4, 1.0, "A", [0.5, 0.45, 0.4])
    (curve,) = result.curves
    assert curve.detail == "free: x - d" and len(curve.points) == 3
    for sp, A in zip(curve.points, curve.q, strict=True):
        w = sp.value
        closed = 1.0 * np.hypot(1.0 - w * w, 0.1 * w)  # m = k = d = 1, c = 0.1
        assert abs(closed - A) <= 1e-8 * A


def test_tracking_refuses_what_it_cannot_do():
    model = pwsys.load(MODELS / "impact.yaml")
    with pytest.raises(pwsys.ParameterError, match="unknown special point"):
        pwsys.track(model, "cusp", "omega", 0.4, 1.0, "A", [0.5, 0.4])
    with pytest.raises(pwsys.ParameterError, match="must differ"):
        pwsys.track(model, "grazing", "omega", 0.4, 1.0, "omega", [0.5, 0.4])
    with pytest.raises(pwsys.ParameterError, match="at least two"):
        pwsys.track(model, "grazing", "omega", 0.4, 1.0, "A", [0.5])


def test_a_fold_of_the_backlash_oscillator_followed_in_the_forcing_amplitude():
    """The jump-up fold of the bent-over backlash response moves to lower frequencies as
    the forcing grows; every located point keeps a multiplier at +1."""
    model = pwsys.load(MODELS / "clearance.yaml")
    result = pwsys.track(model, "fold", "omega", 0.7, 1.0, "F1", [0.02, 0.021, 0.022])
    (curve,) = result.curves
    assert len(curve.points) == 3 and curve.message.startswith("followed")
    omegas = [sp.value for sp in curve.points]
    assert omegas[0] == pytest.approx(0.8994009089, abs=1e-9)
    assert omegas[0] > omegas[1] > omegas[2]
    for sp in curve.points:
        mu = np.array([complex(*m) for m in sp.floquet_multipliers])
        assert np.min(np.abs(mu - 1.0)) <= 1e-6


def test_the_period_doubling_of_the_impacting_orbit_followed_in_the_amplitude():
    """The impact oscillator's period doubling (omega = 0.9606 at A = 0.5, found from the
    branch through omega = 1) followed in A: at every located point a real multiplier is
    -1, and the period-1 orbit on either side, 1e-4 away in omega, has that multiplier on
    either side of -1 (the doubling is where the tracking says)."""
    model = pwsys.load(MODELS / "impact.yaml")
    result = pwsys.track(model, "period_doubling", "omega", 0.95, 1.6, "A", [0.5, 0.51, 0.52],
                         start=1.0)
    (curve,) = result.curves
    assert len(curve.points) == 3 and curve.message.startswith("followed")
    omegas = [sp.value for sp in curve.points]
    assert omegas[0] == pytest.approx(0.9605568, abs=1e-6) and omegas[0] > omegas[1] > omegas[2]
    for sp, a in zip(curve.points, curve.q, strict=True):
        mu = np.array([complex(*m) for m in sp.floquet_multipliers])
        assert np.min(np.abs(mu + 1.0)) <= 1e-6
        sides = []
        for w in (sp.value - 1e-4, sp.value + 1e-4):
            orbit = pwsys.steady_state(model, params={"omega": w, "A": a}, n_max=1,
                                       attracting=False, guess=(np.array(sp.x0), sp.mode0))
            assert orbit.converged and orbit.periods == 1
            m = orbit.floquet_multipliers
            real = m[np.abs(m.imag) < 1e-12].real
            sides.append(real[np.argmin(np.abs(real + 1.0))] + 1.0)
        assert sides[0] * sides[1] < 0, (sp.value, sides)
