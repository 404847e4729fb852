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
