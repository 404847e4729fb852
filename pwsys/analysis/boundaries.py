"""Stick–slip boundaries by linear theory (Duan & Singh 2006, Section 4), for any model.

Assume the system stays in one *locked* mode (e.g. ``stick``) forever. That
mode is linear, so its steady state is the exact harmonic response
``x_p(t) = X w(t)``, where ``w = [1, sin w1 t, cos w1 t, ...]`` is the input
generator and ``X`` solves the Sylvester equation ``A X - X W = -B_w``. Each
guard that leaves the mode is then a known harmonic function of time; its
envelope over one period says whether it would fire (a rising guard fires if
its maximum is positive, a falling one if its minimum is negative). The
parameter values where some guard would fire are the stick–slip regime; its
edges are refined with Brent's method.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.numeric import (
    EITHER,
    FALLING,
    RISING,
    ModelLike,
    NumericModel,
    batch,
    explores,
    numeric_model,
)
from ..core.options import BOUNDARY_SCAN
from ..errors import ParameterError, SimulationError


@dataclass
class BoundaryResult:
    """Where the locked mode's linear response would leave the mode.

    Attributes
    ----------
    intervals : list of [lo, hi]
        Parameter intervals where a guard fires (stick–slip by linear theory).
    locked_intervals : list of [lo, hi]
        The complement in the range: the mode is never left (pure stick).
    values, margin : ndarray
        The scan: margin > 0 where a guard fires (in the guard's units).
    """

    model: str
    parameter: str
    mode: str
    range: tuple[float, float]
    fixed: dict[str, float | str]
    intervals: list[list[float]] = field(default_factory=list)
    locked_intervals: list[list[float]] = field(default_factory=list)
    values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    margin: np.ndarray = field(default_factory=lambda: np.zeros(0))
    units: dict[str, str] = field(default_factory=dict)  # of parameters, states, ...

    def as_dict(self) -> dict[str, Any]:
        return {"model": self.model, "parameter": self.parameter, "mode": self.mode,
                "range": list(self.range), "fixed": self.fixed, "units": self.units,
                "intervals": self.intervals, "locked_intervals": self.locked_intervals}

    def __repr__(self) -> str:  # (without the scan's arrays)
        return (f"BoundaryResult(model={self.model!r}, parameter={self.parameter!r}, "
                f"mode={self.mode!r}, range={self.range!r}, intervals={self.intervals!r}, "
                f"fixed={self.fixed!r})")

    def contains(self, value: float) -> bool:
        """True if ``value`` lies in a stick–slip interval."""
        return any(lo <= value <= hi for lo, hi in self.intervals)


def harmonic_response(model: NumericModel, mode: int) -> np.ndarray:
    """``X`` with ``x_p(t) = X w(t)``: the mode's exact periodic forced response.

    States the mode holds (their flow is zero, like the slip speed in stick)
    keep their initial-state value.

    Raises
    ------
    SimulationError
        If the mode has no bounded periodic response (e.g. a rigid-body drift
        under a mean load, or undamped resonance).
    """
    n = model.n
    M = model.M[0, mode]
    W = M[n:, n:]
    k = W.shape[0]
    # States the mode holds (zero flow row) keep their initial value; solve for the rest.
    held = ~np.any(M[:n] != 0, axis=1)
    free = ~held
    X = np.zeros((n, k))
    X[held, 0] = model.x0[0][held]
    A = M[np.ix_(free, free)]
    B = M[:n][free, n:] + M[np.ix_(free, held)] @ X[held]
    nf = int(free.sum())
    # vec(A X - X W) = (I kron A - W^T kron I) vec(X), column-major vec.
    L = np.kron(np.eye(k), A) - np.kron(W.T, np.eye(nf))
    rhs = -B.reshape(-1, order="F")
    sol = np.linalg.lstsq(L, rhs, rcond=None)[0]
    if np.linalg.norm(L @ sol - rhs) > 1e-9 * max(1.0, np.linalg.norm(rhs)):
        raise SimulationError(f"mode {model.mode_names[mode]} has no periodic steady state "
                              "(its response drifts without bound)")
    X[free] = sol.reshape((nf, k), order="F")
    return X


def guard_margin(model: NumericModel, mode: int, samples: int = 720) -> float:
    """How far the locked response goes past the mode's guards (> 0: it would leave).

    For each transition out of ``mode``: a rising guard contributes the
    maximum of ``g`` over a period, a falling one the negative of its minimum,
    ``either`` the smaller of the two. The largest contribution is returned.
    """
    X = harmonic_response(model, mode)
    st = model.structure
    n = st.n
    om = model.omegas[0]
    if np.any(om != 0):
        T = model.forcing_period()
        cycles = max(1, int(round(T * np.max(np.abs(om)) / (2 * np.pi))))
        t = np.linspace(0.0, T, samples * cycles, endpoint=False)
    else:
        t = np.zeros(1)
    w = model.generator(t)  # (k, size)
    best = -np.inf
    for r in range(int(st.rule_ptr[mode]), int(st.rule_ptr[mode + 1])):
        row = model.guards[0, mode, int(st.rule_guard[r])]
        coeff = row[:n] @ X + row[n:]  # g(t) = coeff . w(t)
        if len(om) == 1:
            c0, cs, cc = coeff[0], coeff[1], coeff[2]
            amp = float(np.hypot(cs, cc))
            gmax, gmin = c0 + amp, c0 - amp
        else:
            g = w @ coeff
            gmax, gmin = float(g.max()), float(g.min())
        direction = int(st.rule_direction[r])
        if direction == RISING:
            m = gmax
        elif direction == FALLING:
            m = -gmin
        else:
            assert direction == EITHER
            m = min(gmax, -gmin)
        best = max(best, m)
    return float(best)


@explores
def boundaries(model: ModelLike, parameter: str, lo: float, hi: float, *,
               params: Mapping[str, float | str] | None = None, mode: str | None = None,
               num: int = BOUNDARY_SCAN) -> BoundaryResult:
    """Parameter intervals in ``[lo, hi]`` where the locked mode's guards would fire.

    Parameters
    ----------
    model : model from ``pwsys.load``
        The model.
    parameter : str
        The parameter scanned.
    lo, hi : float
        The range.
    params : mapping, optional
        Other parameter overrides.
    mode : str, optional
        The locked mode (default: the model's initial mode).
    num : int
        Scan points before the edges are refined.
    """
    fixed = dict(params or {})
    names = tuple(getattr(model, "parameter_names", ()))
    if parameter not in names:
        raise ParameterError(f"unknown parameter '{parameter}' (parameters: "
                             f"{', '.join(names)})")
    if not lo < hi:
        raise ParameterError(f"the range of '{parameter}' needs lo < hi, not [{lo}, {hi}]")
    values = np.linspace(lo, hi, num)
    scan, errors = batch(model, [{**fixed, parameter: float(v)} for v in values])
    bad = next((e for e in errors if e is not None), None)
    if bad is not None:
        raise ParameterError(bad)
    st = scan.structure
    m = st.initial_mode if mode is None else st.mode_index(mode)
    if st.rule_ptr[m + 1] == st.rule_ptr[m]:
        raise SimulationError(f"mode {st.mode_names[m]} has no transitions to test")

    def margin(v: float) -> float:
        return guard_margin(numeric_model(model, {**fixed, parameter: float(v)}), m)

    from scipy.optimize import brentq  # (here: scipy.optimize costs 0.4 s to import)

    marg = np.array([guard_margin(scan[k], m) for k in range(num)])
    edges = []
    for k in range(num - 1):
        a, b = marg[k], marg[k + 1]
        if (a > 0) != (b > 0):
            edges.append(brentq(margin, values[k], values[k + 1], xtol=1e-12 * max(1, abs(hi)),
                                rtol=4 * np.finfo(float).eps))
    intervals: list[list[float]] = []
    inside = marg[0] > 0
    start = lo if inside else None
    for e in edges:
        if inside:
            intervals.append([float(start), float(e)])
            start = None
        else:
            start = e
        inside = not inside
    if inside:
        intervals.append([float(start), float(hi)])
    locked = _complement(intervals, lo, hi)
    return BoundaryResult(model=st.name, parameter=parameter, mode=st.mode_names[m],
                          range=(float(lo), float(hi)), fixed=fixed, intervals=intervals,
                          locked_intervals=locked, values=values, margin=marg,
                          units=dict(st.units))


def _complement(intervals: Sequence[Sequence[float]], lo: float, hi: float) -> list[list[float]]:
    out, cur = [], lo
    for a, b in intervals:
        if a > cur:
            out.append([float(cur), float(a)])
        cur = b
    if cur < hi:
        out.append([float(cur), float(hi)])
    return out
