"""Numbers only: the numeric model, the compiled kernel, runs and their records.

Nothing here imports YAML, sympy, rerun, plotting or an analysis.
"""

from .engine import Runner, RunRecord
from .numeric import ModelLike, NumericModel, ParametricModel, Structure, numeric_model
from .observer import Observer, ObserverGroup
from .options import SimOptions
from .simulate import sample_times, simulate
from .trajectory import Segment, Trajectory, Transition

__all__ = ["ModelLike", "NumericModel", "Observer", "ObserverGroup", "ParametricModel",
           "RunRecord", "Runner", "Segment", "SimOptions", "Structure", "Trajectory",
           "Transition", "numeric_model", "sample_times", "simulate"]
