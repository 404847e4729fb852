"""pwsys: piecewise-linear hybrid systems with exact transitions.

>>> import pwsys
>>> model = pwsys.load("driveline")  # a bundled model by name, or a file path
>>> run = pwsys.simulate(model, 2.0, params={"f": 7}, dt_out=1e-3)
>>> orbit = pwsys.steady_state(model, params={"f": 7})
>>> curve = pwsys.sweep(model, "f", [5.0, 6.0, 7.0])
>>> regimes = pwsys.boundaries(model, "f", 0.5, 40.0)
>>> branch = pwsys.continuation(model, "f", 1.0, 40.0)

``model`` is the same object each time: the loaded model, with parameter
overrides as the ``params`` keyword. ``model.numeric(params)`` is the numeric
model every engine and analysis runs (also accepted directly).
"""

from __future__ import annotations

__version__ = "0.2.0"

from .analysis.boundaries import BoundaryResult, boundaries
from .analysis.continuation import Branch, ContinuationResult, SpecialPoint, continuation
from .analysis.orbit import OrbitGuess, PeriodicOrbit
from .analysis.regimes import Regime, RegimeMap, regimes
from .analysis.stats import OutputStats
from .analysis.steady import steady_state
from .analysis.sweep import SweepPoint, SweepResult, sweep
from .analysis.tracking import Curve, TrackResult, track
from .core import (
    NumericModel,
    Observer,
    RunRecord,
    Segment,
    SimOptions,
    Trajectory,
    Transition,
    simulate,
)
from .errors import ModelError, ParameterError, PwsysError, SimulationError
from .spec import CompiledModel, build, load, loads
from .spec.library import bundled as bundled_models
from .warmup import warmup

Model = CompiledModel

__all__ = [
    "BoundaryResult", "Branch", "CompiledModel", "ContinuationResult", "Curve", "Model",
    "ModelError", "NumericModel", "Observer", "OrbitGuess", "OutputStats", "ParameterError",
    "PeriodicOrbit", "PwsysError", "Regime", "RegimeMap", "RunRecord", "Segment", "SimOptions",
    "SimulationError", "SpecialPoint", "SweepPoint", "SweepResult", "TrackResult", "Trajectory",
    "Transition", "__version__", "boundaries", "build", "bundled_models", "continuation",
    "load", "loads",
    "regimes", "simulate", "steady_state", "sweep", "track", "warmup",
]
