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
