"""What a simulation returns: exact samples and the list of transitions."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Transition:
    """One discrete transition, located exactly.

    Attributes
    ----------
    t : float
        Event time (s).
    source, target : str
        Mode names before and after.
    name : str
        The transition's name (``source->target`` unless the model names it).
    guard : str
        The guard expression that crossed zero.
    direction : str
        ``rising``, ``falling`` or ``either``.
    guard_value : float
        The guard's value at ``t`` (≈ 0: the location residual).
    condition : str or None
        The condition checked at ``t`` (``None`` if the transition has none).
    condition_value : bool or None
        Its value at ``t``.
    state_before, state_after : ndarray
        Physical state just before and just after the reset.
    immediate : bool
        True if the guard was already at zero on entry to ``source`` and
        pointed out of it (an event iteration at one instant).
    alternatives : tuple of str
        Composed models: the other continuations of this event that were consistent
        too and equally preferred (as many elements changing, as many stuck); the one
        taken is the first in the elements' order. Non-empty: the motion is not
        unique here.
    """

    t: float
    source: str
    target: str
    name: str
    guard: str
    direction: str
    guard_value: float
    condition: str | None
    condition_value: bool | None
    state_before: np.ndarray
    state_after: np.ndarray
    immediate: bool = False
    alternatives: tuple[str, ...] = ()


@dataclass(frozen=True)
class Segment:
    """A piece of flow in one mode: ``z(t) = expm(M (t - t0)) z0`` on ``[t0, t1]``."""

    t0: float
    t1: float
    mode: int
    z0: np.ndarray  # augmented state at t0


@dataclass
class Trajectory:
    """Exact samples of a run plus its transitions.

    Attributes
    ----------
    t : ndarray, shape (k,)
        Sample times.
    x : ndarray, shape (k, n)
        States at the sample times.
    y : ndarray, shape (k, n_out)
        Outputs at the sample times.
    mode : ndarray of int, shape (k,)
        Index of the active mode at each sample.
    transitions : list of Transition
    status : str
        ``"completed"``, ``"zeno"``, ``"event_loop"``, ``"max_events"``, ``"timeout"``,
        ``"diverged"``, ``"left_mode"`` (the state left its mode through the guard it had
        just crossed, without a transition), ``"inconsistent"`` (a composed model's event
        none of whose candidate combinations is consistent) or ``"solver_failed"`` (a
        non-linear mode's ``solve_ivp``).
    message : str
        Human-readable reason when ``status`` is not ``"completed"``.
    final_state, final_mode, final_time :
        Where the run ended (the start of a continuation).
    segments : list of Segment
        The exact flow piece by piece (for exact metrics over an orbit).
    jacobian : ndarray or None
        ``d x(final_time) / d x(t0)`` when run with ``sensitivity=True``.
    units : dict
        Unit of every state and output that declares one.
    zeno_time : float or None
        Where transitions accumulate, for status ``"zeno"``.
    regions : dict
        Composed models: each element's mode in each of the model's modes (element ->
        names, in mode order); :meth:`element_modes` gives them at the samples.
    """

    state_names: tuple[str, ...]
    output_names: tuple[str, ...]
    mode_names: tuple[str, ...]
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    mode: np.ndarray
    transitions: list[Transition] = field(default_factory=list)
    status: str = "completed"
    message: str = ""
    final_time: float = 0.0
    final_state: np.ndarray | None = None
    final_mode: int = 0
    parameters: dict[str, float] = field(default_factory=dict)
    segments: list[Segment] = field(default_factory=list)
    jacobian: np.ndarray | None = None
    units: dict[str, str] = field(default_factory=dict)
    zeno_time: float | None = None
    regions: dict[str, tuple[str, ...]] = field(default_factory=dict)

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    def __getitem__(self, name: str) -> np.ndarray:
        """Samples of a state or output by name."""
        if name in self.state_names:
            return self.x[:, self.state_names.index(name)]
        if name in self.output_names:
            return self.y[:, self.output_names.index(name)]
        if name == "t":
            return self.t
        raise KeyError(f"no state or output '{name}' (have: "
                       f"{', '.join(self.state_names + self.output_names)})")

    @property
    def event_times(self) -> np.ndarray:
        return np.array([tr.t for tr in self.transitions])

    def mode_name_at_samples(self) -> list[str]:
        return [self.mode_names[i] for i in self.mode]

    def element_modes(self) -> dict[str, list[str]]:
        """Composed models: each element's mode at every sample (element -> names);
        empty for a model whose modes are written by hand."""
        return {el: [modes[i] for i in self.mode] for el, modes in self.regions.items()}

    def to_pandas(self) -> Any:
        """The samples as a ``pandas.DataFrame`` indexed by ``t``: the mode, then every
        state and output (units in ``attrs["units"]``; needs pandas)."""
        from .frames import frame

        cols: dict[str, Any] = {"t": self.t, "mode": self.mode_name_at_samples()}
        cols.update({n: self.x[:, i] for i, n in enumerate(self.state_names)})
        cols.update({n: self.y[:, i] for i, n in enumerate(self.output_names)})
        return frame(cols, units={"t": "s", **self.units}, index="t")

    def to_xarray(self) -> Any:
        """The samples as an ``xarray.Dataset`` over ``t``, every variable with its unit
        (needs xarray and pandas)."""
        from .frames import dataset

        return dataset(self.to_pandas())
