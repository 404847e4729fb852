"""Special points followed in two parameters: grazing, fold and period-doubling curves.

A special point located by :func:`~pwsys.analysis.continuation.continuation` in the
first parameter ``P`` is followed as the second parameter ``Q`` steps over its
values: at each ``Q`` the branch is continued over a short window of ``P`` around
the point predicted (secant) from the last two, and the special point of the same
kind (for grazing and vanishing segments: of the same guard or mode) nearest the
prediction is located again, to the engine's accuracy. Where the window holds no such
point the step in ``Q`` is halved, never the window widened (a point far from its
prediction would belong to another curve). A curve ends where it leaves ``P``'s range
or is lost.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.numeric import ModelLike, explores
from ..core.options import N_MAX, TOL
from ..errors import ParameterError, PwsysError
from .continuation import SPECIAL_TYPES, SpecialPoint, continuation
from .orbit import OrbitGuess
from .steady import steady_state

WINDOW = 0.02  # the first window's half width, as a fraction of P's range
FIRST_WIDER = 5.0  # the first window of a curve (no secant prediction yet) is this wider
MAX_HALVINGS = 6  # of a step in the second parameter before a curve is given up


@dataclass
class Curve:
    """One special point followed in ``(P, Q)``."""

    type: str
    detail: str  # the guard or mode (grazing, vanishing segment), else ""
    points: list[SpecialPoint] = field(default_factory=list)  # value: P; see ``q``
    q: list[float] = field(default_factory=list)  # the second parameter at each point
    message: str = ""  # why the curve ends

    def as_dict(self) -> dict[str, Any]:
        return {"type": self.type, "detail": self.detail, "message": self.message,
                "points": [{**p.as_dict(), "value2": q} for p, q in
                           zip(self.points, self.q, strict=True)]}


@dataclass
class TrackResult:
    """Curves of special points in two parameters."""

    model: str
    type: str
    parameter: str
    parameter2: str
    fixed: dict[str, float | str]
    curves: list[Curve] = field(default_factory=list)
    units: dict[str, str] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"model": self.model, "type": self.type, "parameter": self.parameter,
                "parameter2": self.parameter2, "fixed": self.fixed, "units": self.units,
                "curves": [c.as_dict() for c in self.curves]}


@explores
def track(model: ModelLike, kind: str, parameter: str, lo: float, hi: float,
          parameter2: str, values2: Sequence[float], *,
          params: Mapping[str, float | str] | None = None, n_max: int = N_MAX,
          tol: float = TOL, start: float | None = None,
          progress: Callable[[int, int], None] | None = None) -> TrackResult:
    """Follow every special point of type ``kind`` found in ``parameter`` over
    ``[lo, hi]`` at ``parameter2 = values2[0]`` through the other ``values2``.

    Parameters
    ----------
    model : model from ``pwsys.load``
    kind : str
        ``"grazing"``, ``"fold"``, ``"period_doubling"``, ``"torus"`` or
        ``"vanishing_segment"``.
    parameter, lo, hi :
        The first parameter and its range.
    parameter2 : str
        The second parameter; ``values2`` its values, in order.
    params : mapping, optional
        Other parameter overrides.
    start : float, optional
        Where the first continuation (at ``values2[0]``) starts, as in
        :func:`~pwsys.analysis.continuation.continuation` (default ``lo``): the branch
        that holds the special points sought.
    progress : callable, optional
        ``progress(done, total)`` over the values of ``parameter2``.

    Returns
    -------
    TrackResult
        One curve per special point found at the first value.
    """
    if kind not in SPECIAL_TYPES:
        raise ParameterError(f"unknown special point '{kind}' (one of "
                             f"{', '.join(SPECIAL_TYPES)})")
    fixed = dict(params or {})
    names = tuple(getattr(model, "parameter_names", ()))
    for name in (parameter, parameter2):
        if name not in names:
            raise ParameterError(f"unknown parameter '{name}' (parameters: "
                                 f"{', '.join(names)})")
    if parameter2 == parameter or parameter2 in fixed or parameter in fixed:
        raise ParameterError("the two parameters must differ and not be fixed with -p")
    qs = [float(v) for v in values2]
    if len(qs) < 2 or not np.all(np.isfinite(qs)):
        raise ParameterError(f"'{parameter2}' needs at least two finite values")
    first = continuation(model, parameter, lo, hi, params={**fixed, parameter2: qs[0]},
                         n_max=n_max, tol=tol, start=start)
    seeds = [s for s in first.special_points if s.type == kind and s.branch == 0]
    out = TrackResult(model=first.model, type=kind, parameter=parameter,
                      parameter2=parameter2, fixed=fixed, units=first.units)
    curves = [Curve(type=kind, detail=s.detail, points=[s], q=[qs[0]]) for s in seeds]
    span = hi - lo
    for j, q in enumerate(qs[1:], start=1):
        if progress:
            progress(j, len(qs))
        for c in curves:
            if not c.message:
                _advance(model, parameter, lo, hi, span, parameter2, q, fixed, c, n_max, tol)
    for c in curves:
        c.message = c.message or f"followed to {parameter2}={qs[-1]:g}"
    out.curves = curves
    if progress:
        progress(len(qs), len(qs))
    return out


def _advance(model: ModelLike, parameter: str, lo: float, hi: float, span: float,
             parameter2: str, q: float, fixed: dict, c: Curve, n_max: int, tol: float
             ) -> None:
    """Bring curve ``c`` to ``parameter2 = q``, halving the step in ``parameter2`` where
    the point is not found near its prediction (a curve that moves fast, or leaves the
    range); a point found far from its prediction is another curve's, never taken."""
    target = q
    halvings = 0
    while c.q[-1] != q:
        p = [s.value for s in c.points]
        guess = p[-1] if len(p) < 2 else p[-1] + (p[-1] - p[-2]) * (target - c.q[-1]) / (
            c.q[-1] - c.q[-2])
        # Without a secant yet the prediction is rough: a wider first window.
        width = WINDOW * span * (1.0 if len(p) >= 2 else FIRST_WIDER)
        found = _locate_near(model, parameter, guess, lo, hi, width,
                             {**fixed, parameter2: target}, c, n_max, tol)
        if not isinstance(found, str):
            c.points.append(found)
            c.q.append(target)
            target, halvings = q, 0
            continue
        halvings += 1
        if halvings > MAX_HALVINGS:
            edge = min(abs(c.points[-1].value - lo), abs(c.points[-1].value - hi))
            where = (f"it leaves the range of {parameter}" if edge <= WINDOW * span
                     else found)
            c.message = (f"lost after {parameter2}={c.q[-1]:g} ({parameter}="
                         f"{c.points[-1].value:.10g}): {where}")
            return
        target = c.q[-1] + 0.5 * (target - c.q[-1])


def _locate_near(model: ModelLike, parameter: str, guess: float, lo: float, hi: float,
                 width: float, params: dict, curve: Curve, n_max: int, tol: float
                 ) -> SpecialPoint | str:
    """The special point of ``curve``'s kind and detail nearest ``guess`` within ``width``
    of it, from the branch continued over that window (or why there is none)."""
    a, b = max(lo, guess - width), min(hi, guess + width)
    if not a < b:
        return f"the prediction {parameter}={guess:.6g} is outside the range"
    last = curve.points[-1]
    guess_orbit = OrbitGuess(x0=np.array(last.x0), mode0=last.mode0, periods=last.periods)
    why = "no such point near the prediction"
    # The window's branch starts from the curve's last orbit (Newton at the new values),
    # not from rest (the motion from rest may settle elsewhere): at the window's lower
    # end, else at its upper end or the prediction (a fold's branch lies on one side).
    for at in (a, b, guess):
        try:
            start = steady_state(model, params={**params, parameter: at}, n_max=n_max,
                                 tol=tol, guess=guess_orbit)
            if not start.converged:
                continue
            res = continuation(model, parameter, a, b, params=params, n_max=n_max, tol=tol,
                               start=start)
        except PwsysError as exc:
            why = str(exc)
            continue
        hits = [s for s in res.special_points if s.type == curve.type and s.branch == 0
                and s.detail == curve.detail]
        if hits:
            return min(hits, key=lambda s: abs(s.value - guess))
    return why


__all__ = ["Curve", "TrackResult", "track"]
