"""What a steady-state search returns: the periodic orbit, with what its readers need."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.engine import RunRecord
from ..core.trajectory import Segment, Transition
from .stats import OutputStats


@dataclass
class PeriodicOrbit:
    """A periodic steady state (or the honest report that none was found).

    Attributes
    ----------
    converged : bool
        True if an orbit was found to ``tol``.
    method : str
        ``"shooting"`` (Newton on the period map), ``"integration"`` (plain
        time integration settled), or ``"none"``.
    forcing_period : float
        ``T`` of the inputs (s).
    periods : int or None
        ``n`` of a period-n orbit.
    t0, x0, mode0 :
        A point of the orbit: the state at the phase ``t0`` of the forcing, and
        its mode. ``pwsys.simulate(model, t0 + period, t0=t0, x0=x0,
        mode=mode0)`` runs the orbit again.
    floquet_multipliers : ndarray
        Eigenvalues of the period-``n`` map's Jacobian (active states only),
        largest modulus first.
    stable : bool or None
        All multipliers inside the unit circle (None if not converged).
    residual : float
        ``|P^n(x0) - x0|`` relative to ``1 + |x0|``.
    outputs : dict of OutputStats
        Max, min, mean and rms of every state and output over the orbit.
    mode_fraction : dict
        Time fraction of the orbit spent in each mode.
    record : RunRecord or None
        The exact run of the orbit's span (``n T``); None for a smoothed model.
    other_start : bool
        True if the motion from the search's start does not reach this orbit: it was
        found from another start (attractors coexist; ``message`` says how).
    """

    model: str
    parameters: dict[str, float]
    converged: bool
    method: str
    forcing_period: float
    periods: int | None
    t0: float
    x0: np.ndarray
    mode0: str
    floquet_multipliers: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    stable: bool | None = None
    residual: float = float("nan")
    iterations: int = 0
    periods_integrated: int = 0
    outputs: dict[str, OutputStats] = field(default_factory=dict)
    mode_fraction: dict[str, float] = field(default_factory=dict)
    active_states: tuple[str, ...] = ()
    state_names: tuple[str, ...] = ()
    message: str = ""
    record: RunRecord | None = field(default=None, repr=False)
    units: dict[str, str] = field(default_factory=dict, repr=False)
    other_start: bool = False
    # (record, its transition names): ``sequence``, made once per record.
    _sequence: tuple | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def period(self) -> float | None:
        """``n T`` (s), or None if no orbit was found."""
        return None if self.periods is None else self.periods * self.forcing_period

    @property
    def transitions(self) -> list[Transition]:
        """The transitions over one orbit (over the last period examined if none)."""
        return [] if self.record is None else self.record.transitions

    @property
    def segments(self) -> list[Segment]:
        """The orbit's exact flow pieces over its span."""
        return [] if self.record is None else self.record.segments

    @property
    def sequence(self) -> tuple[str, ...]:
        """Names of the transitions of one orbit, in order: its structure."""
        rec = self.record
        if rec is None:
            return ()
        made = self._sequence
        if made is None or made[0] is not rec:
            made = self._sequence = (rec, rule_names(rec.model.structure, rec.tr_rule))
        return made[1]

    @property
    def event_phases(self) -> np.ndarray:
        """Times of the orbit's transitions as fractions of its span after ``t0``."""
        if self.record is None:
            return np.zeros(0)
        span = (self.periods or 1) * self.forcing_period
        return (self.record.tr_t - self.t0) / span

    @property
    def transitions_per_period(self) -> float:
        """Transitions per forcing period over the orbit."""
        count = 0 if self.record is None else len(self.record.tr_t)
        return count / (self.periods or 1)

    def entries_per_period(self, mode: str | None = None) -> float | dict[str, float]:
        """How often per forcing period the orbit enters ``mode`` (all modes: a dict)."""
        rec = self.record
        per = entries(None if rec is None else rec.model.structure,
                      () if rec is None else rec.tr_rule, self.mode_fraction, self.periods or 1)
        return per if mode is None else per.get(mode, 0.0)

    def to_pandas(self) -> Any:
        """The orbit's statistics as a ``pandas.DataFrame``: one row per state and output,
        columns max, min, mean, rms (units in ``attrs["units"]``; needs pandas)."""
        from ..core.frames import STATS, frame

        names = list(self.outputs)
        cols: dict[str, Any] = {"signal": names}
        cols.update({s: [getattr(self.outputs[n], s) for n in names] for s in STATS})
        return frame(cols, model=self.model, units=self.units, index="signal")

    def as_dict(self) -> dict[str, Any]:
        """The JSON document of ``pwsys steady``."""
        counts: dict[str, int] = {}
        trs = self.transitions
        for tr in trs:
            key = f"{tr.source}->{tr.target}"
            counts[key] = counts.get(key, 0) + 1
        return {
            "model": self.model,
            "parameters": self.parameters,
            "units": dict(self.units),
            "converged": self.converged,
            "method": self.method,
            "message": self.message,
            "other_start": self.other_start,
            "forcing_period": self.forcing_period,
            "period": self.period,
            "periods": self.periods,
            "residual": self.residual,
            "iterations": self.iterations,
            "periods_integrated": self.periods_integrated,
            "stable": self.stable,
            "floquet_multipliers": [[float(m.real), float(m.imag)]
                                    for m in self.floquet_multipliers],
            "floquet_moduli": [float(abs(m)) for m in self.floquet_multipliers],
            "active_states": list(self.active_states),
            "t0": self.t0,
            "x0": dict(zip(self.state_names, map(float, self.x0), strict=True)),
            "mode0": self.mode0,
            "transitions_per_period": self.transitions_per_period,
            "transition_counts": counts,
            "mode_fraction": self.mode_fraction,
            "outputs": {k: v.as_dict() for k, v in self.outputs.items()},
            "transitions": [{"t": tr.t, "source": tr.source, "target": tr.target,
                             "guard": tr.guard} for tr in trs],
        }


@dataclass(frozen=True)
class OrbitGuess:
    """A start for the steady-state search: a state at the forcing phase ``t0``, its mode,
    and the period (in forcing periods) of the orbit sought first."""

    x0: np.ndarray
    mode0: str
    periods: int = 1


def rule_names(structure: Any, rules: np.ndarray) -> tuple[str, ...]:
    """The names of the transition rules ``rules`` (an orbit's sequence)."""
    names = structure.rule_name
    return tuple([names[r] for r in rules.tolist()])


def entries(structure: Any, rules: np.ndarray | tuple, modes: Any, periods: int
            ) -> dict[str, float]:
    """How often per forcing period an orbit of ``periods`` periods whose transitions fire
    ``rules`` enters each of ``modes`` (names)."""
    counts = dict.fromkeys(modes, 0)
    if len(rules):
        names, target = structure.mode_names, structure.rule_target.tolist()
        for r in rules.tolist():
            counts[names[target[r]]] += 1
    return {k: v / periods for k, v in counts.items()}
