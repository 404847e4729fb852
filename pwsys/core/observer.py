"""What watches a run as it happens: progress bars, live recordings."""

from __future__ import annotations

import numpy as np

from .numeric import NumericModel
from .trajectory import Trajectory, Transition


class Observer:
    """Receives a run as it happens. Subclass and override what you need."""

    def on_start(self, model: NumericModel, t0: float, x0: np.ndarray, mode: str) -> None:
        """Called once before the first segment."""

    def on_samples(self, mode: str, t: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        """Samples of one segment (between two events) in one mode."""

    def on_transition(self, transition: Transition) -> None:
        """Called after every transition."""

    def on_progress(self, t: float, t_end: float) -> None:
        """Called as the run advances, with the current time."""

    def on_end(self, trajectory: Trajectory) -> None:
        """Called once with the finished trajectory."""


class ObserverGroup(Observer):
    """Forwards every call to several observers (e.g. a progress bar and a recorder)."""

    def __init__(self, *observers: Observer | None):
        self.observers = [o for o in observers if o is not None]

    def on_start(self, model: NumericModel, t0: float, x0: np.ndarray, mode: str) -> None:
        for o in self.observers:
            o.on_start(model, t0, x0, mode)

    def on_samples(self, mode: str, t: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        for o in self.observers:
            o.on_samples(mode, t, x, y)

    def on_transition(self, transition: Transition) -> None:
        for o in self.observers:
            o.on_transition(transition)

    def on_progress(self, t: float, t_end: float) -> None:
        for o in self.observers:
            o.on_progress(t, t_end)

    def on_end(self, trajectory: Trajectory) -> None:
        for o in self.observers:
            o.on_end(trajectory)
