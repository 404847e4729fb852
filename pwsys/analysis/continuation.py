"""Pseudo-arclength continuation of periodic orbits in one parameter, with bifurcations.

The unknowns are the orbit's start ``x`` (at the forcing phase ``t0``, in mode
``m``) and the parameter ``lam``; the equations are the periodicity of the exact
period-n map on the active states (a held or cyclic state keeps its predicted
value) and the arclength condition ``tau . W (u - u_k) = h`` along the tangent
``tau`` of the last point (``W`` scales every unknown by its size on the branch,
the parameter by the range). ``P``'s Jacobian in ``x`` is exact (the kernel's
saltation product); in ``lam`` it is a forward difference. So the branch goes
through folds, where a sweep jumps.

Away from folds (no Floquet multiplier within :data:`NATURAL_GAP` of +1) the
orbit is isolated at fixed ``lam``, and the corrector holds ``lam`` at the
predictor's value instead of the arclength condition: Newton on ``x`` alone
(:func:`~.shooting.newton`, compiled), on one model, with no derivative in
``lam``. There the tangent is the derivative of the quadratic through the last
three points (a second-order estimate: a predictor needs no more), so a step
costs the maps of its Newton iterations and nothing else; near a fold, at a
change of the transition sequence or of the section, the tangent is the null
vector of the Jacobian, as the fold test and the arclength corrector need.

Between two points of the branch the test functions are watched, and a sign
change is located by bisection with secant steps in the arclength (each trial
point is a corrected orbit):

* **fold** -- the tangent's parameter component (a real multiplier through +1);
* **period doubling** -- ``prod(1 + mu)`` (a real multiplier through -1);
* **torus** -- the largest modulus of a complex pair through 1;
* **grazing** and **vanishing segment** -- a change of the orbit's transition
  sequence (compared up to rotation): located by bisection between the last
  orbit with the old sequence and the first with the new one; it is grazing when
  the new (or lost) transition crosses its guard with a rate near zero (a guard
  tangent to the orbit), a vanishing segment when a mode's time on the orbit
  shrinks to zero.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from ..core.numeric import FALLING, RISING, ModelLike, NumericModel, batch, explores
from ..core.options import MAX_EVENTS, N_MAX, TOL, SimOptions
from ..errors import ParameterError, SimulationError
from .orbit import PeriodicOrbit
from .shooting import KernelMap, PeriodImage, newton, residual
from .stats import guard_extrema, segment_states
from .steady import build_orbit, period_map, steady_state
from .sweep import SweepPoint, derive

STEP = 0.02  # default arclength step (the parameter range is 1)
MAX_STEP = 0.05  # (a branch drawn from points at most this far apart looks smooth)
MIN_STEP = 1e-7
MAX_CORRECTOR = 12  # Newton iterations of one corrector
LOCATE_TOL = 1e-12  # special points are located to this fraction of a step
GRAZING_RATE = 1e-3  # a crossing this slow (relative) is a guard touching the orbit
NEAR_GRAZING = 1e-5  # a branch ending this close (relative) to a guard ends at grazing
GRAZING_MARGIN = 1e-12  # a grazing point reached by extrapolation: this far from the guard
TOUCH_SAMPLES = 2000  # per forcing period: where an orbit nears a guard it also crosses
FD_STEP = 1e-7  # relative step of the parameter derivative
TURN = 0.8  # least cosine between consecutive tangents of an accepted step
GROW_TURN = 0.995  # least cosine between them for a longer next step (6 degrees)
REACH = 0.5  # farthest a corrected point may lie from its predictor, in steps
SECTION_GAP = 0.02  # nearest a transition may come to the section (fraction of a period)
SWITCH_STEP = 1e-3  # first step onto a doubled branch (scaled arclength)
REPORT_BLOCK = 256  # reported orbits whose complete models are packed together
MAX_CHANGES = 8  # changes of the transition sequence located within one step
SAME_CHANGE = 1e-9  # closer than this fraction of the step, two changes are one
NATURAL_GAP = 0.2  # nearest a multiplier may be to +1 for a corrector at fixed parameter
SMOOTH_MULTIPLIER = 1e-3  # a located fold / doubling / torus has its multiplier this close

SPECIAL_TYPES = ("fold", "period_doubling", "torus", "grazing", "vanishing_segment")


@dataclass
class SpecialPoint:
    """A bifurcation located on a branch."""

    type: str  # one of SPECIAL_TYPES
    value: float
    branch: int
    index: int  # it lies between points index - 1 and index of the branch
    detail: str  # the guard or mode involved ("" for fold, period doubling, torus)
    floquet_multipliers: list[list[float]]
    x0: list[float]
    mode0: str
    t0: float
    period: float
    periods: int = 1  # of the branch's orbits, in forcing periods
    stable: bool | None = None
    outputs: dict[str, dict[str, float]] = field(default_factory=dict)  # of its orbit

    def as_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass
class Branch:
    """A branch of periodic orbits: its points in arclength order."""

    id: int
    periods: int
    points: list[SweepPoint] = field(default_factory=list)
    message: str = ""  # how each end of the branch was reached

    def as_dict(self, state_names: Sequence[str] | None = None) -> dict[str, Any]:
        return {"id": self.id, "periods": self.periods, "message": self.message,
                "points": [p.as_dict(state_names) for p in self.points]}


@dataclass
class ContinuationResult:
    """Branches of periodic orbits in one parameter and their special points."""

    model: str
    parameter: str
    fixed: dict[str, float | str]
    branches: list[Branch] = field(default_factory=list)
    special_points: list[SpecialPoint] = field(default_factory=list)
    units: dict[str, str] = field(default_factory=dict)  # of parameters, states, inputs
    state_names: tuple[str, ...] = ()  # the keys of the points' x0 in as_dict

    def as_dict(self) -> dict[str, Any]:
        """The JSON document of ``pwsys continue``."""
        names = self.state_names or None
        return {"model": self.model, "parameter": self.parameter, "fixed": self.fixed,
                "units": self.units, "branches": [b.as_dict(names) for b in self.branches],
                "special_points": [s.as_dict() for s in self.special_points]}

    def to_pandas(self) -> Any:
        """One row per branch point (a ``pandas.DataFrame``, needs pandas): the branch,
        the parameter, period and stability, then ``<name>_max`` ... ``<name>_rms``;
        the special points are in :attr:`special_points`."""
        from ..core.frames import frame, stat_columns

        rows = [(b, p) for b in self.branches for p in b.points]
        pts = [p for _, p in rows]
        cols: dict[str, Any] = {
            "branch": [b.id for b, _ in rows], self.parameter: [p.value for p in pts],
            "periods": [p.periods for p in pts], "stable": [p.stable for p in pts],
            "transitions_per_period": [p.transitions_per_period for p in pts],
            **stat_columns(pts)}
        return frame(cols, model=self.model, units=self.units)

    def _repr_html_(self) -> str:
        from ..core.frames import html_summary

        rows = [[s.type, s.value, s.branch, s.detail] for s in self.special_points]
        return html_summary(repr(self), ["special point", self.parameter, "branch", "detail"],
                            rows)

    def __repr__(self) -> str:  # (every orbit of every branch would be tens of kB)
        kinds: dict[str, int] = {}
        for s in self.special_points:
            kinds[s.type] = kinds.get(s.type, 0) + 1
        points = sum(len(b.points) for b in self.branches)
        found = ", ".join(f"{n} {k}" for k, n in kinds.items()) or "none"
        return (f"ContinuationResult(model={self.model!r}, parameter={self.parameter!r}, "
                f"{len(self.branches)} branch(es), {points} points, special points: "
                f"{found}, fixed={self.fixed!r})")


@dataclass(eq=False)
class _Point:
    """A corrected orbit on the branch: the unknowns, the orbit's map and its tangent."""

    x: np.ndarray
    lam: float
    mode: int
    image: PeriodImage
    iterations: int
    tau: np.ndarray | None = None  # unit tangent in scaled unknowns (x..., lam)
    mults: np.ndarray | None = None
    t0: float = 0.0  # the section: the forcing phase (time) where x is the state
    orbit: PeriodicOrbit | None = None  # as reported (made once, by _Tracer.orbit)
    estimated: bool = False  # tau from the points before (_Tracer._tangent_along)
    seq: tuple[str, ...] | None = None  # the transition sequence (made once, by sequence)
    natural: bool = False  # corrected at the predictor's parameter value (_Tracer.correct)

    @cached_property
    def u(self) -> np.ndarray:
        """The unknowns ``(x..., lam)`` (read only: a point is not moved)."""
        u = np.append(self.x, self.lam)
        u.flags.writeable = False
        return u


class _Shooting:
    """The period-n shooting problem of one model and parameter, at any parameter value."""

    def __init__(self, model: ModelLike, parameter: str, fixed: Mapping[str, float | str],
                 n: int, tol: float, options: SimOptions):
        self.model, self.parameter, self.fixed = model, parameter, dict(fixed)
        self.n, self.tol, self.options = n, tol, options
        self._models: dict[float, NumericModel] = {}
        self._reports: dict[float, NumericModel] = {}  # complete models, packed together
        self._base: NumericModel | None = None
        self._pmap: KernelMap | None = None
        self.t0: float | None = None  # the section (None: the model's initial time)

    def numeric(self, lam: float, signals: bool = False) -> NumericModel:
        """The numeric model at ``lam``: for period maps only (its outputs NaN, not made,
        unless they cost nothing: see CompiledModel.numeric) unless ``signals``, as the
        statistics of a reported orbit need."""
        nm = self._reports.get(lam)  # (a complete model serves period maps too)
        if nm is not None:
            return nm
        nm = self._models.get(lam)
        if nm is None or signals and not nm.signals_made:
            if len(self._models) > 8:
                self._models.clear()
            # Only what reads the parameter is evaluated again (see CompiledModel.numeric).
            nm = self._models[lam] = self.model.numeric(
                {**self.fixed, self.parameter: lam}, like=self._base,
                signals=signals or self._base is None)
            if self._base is None:
                self._base = nm
        return nm

    def prepare_reports(self, points: Sequence[_Point]) -> None:
        """The complete numeric models of ``points`` (the orbits a branch reports): a
        point's own where its outputs were made with it, the others packed in one
        vectorised call with what runs and statistics derive from them (each costs a
        fraction of a model made on its own). They replace those of the call before."""
        self._reports.clear()  # (the models of the block before)
        todo = set()
        at = self.model.parameter_names.index(self.parameter)
        for p in points:
            own = p.image.record.model if p.image.record is not None else None
            if own is not None and own.signals_made and \
                    own.structure is self.model.structure and own.parameters[0, at] == p.lam:
                self._reports[p.lam] = own
            else:
                todo.add(float(p.lam))
        todo -= set(self._reports)
        if not todo:
            return
        lams = sorted(todo)
        sets, errors = batch(self.model, [{**self.fixed, self.parameter: v} for v in lams])
        derive(sets, self.options)
        for k, lam in enumerate(lams):
            if errors[k] is None:
                self._reports[lam] = sets[k]

    def reported(self, lam: float) -> tuple[NumericModel, KernelMap]:
        """The complete numeric model at ``lam`` and a period map on it (for results)."""
        nm = self.numeric(lam, signals=True)
        pm = period_map(nm, self.options, like=self._pmap)  # (the one map, re-pointed)
        if isinstance(pm, KernelMap):
            self._pmap = pm
        if self.t0 is not None:
            pm.t0 = self.t0
        return nm, pm

    def pmap(self, lam: float) -> KernelMap:
        nm = self.numeric(lam)
        pm = period_map(nm, self.options, like=self._pmap)
        if not isinstance(pm, KernelMap):
            raise ParameterError("continuation needs the exact engine: this model has a "
                                 "non-linear (smoothed) mode")
        self._pmap = pm
        if self.t0 is not None:
            pm.t0 = self.t0
        return pm

    def image(self, x: np.ndarray, mode: int, lam: float, sensitivity: bool = True
              ) -> PeriodImage:
        img = self.pmap(lam)(x, mode, self.n, sensitivity)
        if not img.ok:
            raise SimulationError(img.message)
        return img

    def dlam(self, x: np.ndarray, mode: int, lam: float, img: PeriodImage) -> np.ndarray:
        """``dP/dlam`` at ``(x, lam)`` by a forward difference (on the active states)."""
        d = FD_STEP * max(1.0, abs(lam))
        other = self.image(x, mode, lam + d, sensitivity=False)
        out = (other.x - img.x) / d if other.mode == img.mode else np.zeros_like(img.x)
        out[~img.active] = 0.0
        return out

    def system(self, x: np.ndarray, img: PeriodImage, f_lam: np.ndarray) -> np.ndarray:
        """``[dF/dx  dF/dlam]``: periodicity on the active states, holding elsewhere."""
        n = len(x)
        A = np.zeros((n, n + 1))
        act = img.active
        J = img.jacobian if img.jacobian is not None else np.eye(n)
        A[act, :n] = J[act] - np.eye(n)[act]
        A[act, n] = f_lam[act]
        hold = ~act
        A[hold, :n] = np.eye(n)[hold]
        return A


@explores
def continuation(model: ModelLike, parameter: str, lo: float, hi: float, *,
                 params: Mapping[str, float | str] | None = None,
                 start: float | PeriodicOrbit | None = None, step: float = STEP,
                 max_step: float = MAX_STEP, max_points: int = 1000, n_max: int = N_MAX,
                 tol: float = TOL, max_events: int = MAX_EVENTS,
                 progress: Callable[[float], None] | None = None) -> ContinuationResult:
    """Continue the periodic orbit through ``parameter`` over ``[lo, hi]``.

    Parameters
    ----------
    model : model from ``pwsys.load``
        The model (the loaded model: continuation varies a parameter).
    parameter : str
        The continuation parameter.
    lo, hi : float
        Its range; the branch ends where it leaves the range.
    params : mapping, optional
        Other parameter overrides.
    start : float or PeriodicOrbit, optional
        Where to start: a parameter value (the attracting steady state there is found
        first), or an orbit of the model at ``params`` plus its value of ``parameter``
        (e.g. from ``steady_state``); default ``lo``. Inside the range the branch is
        followed both ways.
    step, max_step : float
        Initial and largest arclength step, as a fraction of the range (the states
        are scaled by their size on the start orbit).
    max_points : int
        Bound on the points of the branch.
    n_max : int
        Largest period of the start orbit sought (the branch keeps that period).
    tol : float
        Periodicity tolerance of every point.
    progress : callable, optional
        ``progress(fraction)`` of the range covered, as the branch grows.

    Returns
    -------
    ContinuationResult
        One branch (its points, stable and unstable) and its special points.
    """
    fixed = dict(params or {})
    names = tuple(getattr(model, "parameter_names", ()))
    if not hasattr(model, "numeric") or not names:
        raise ParameterError("continuation needs the loaded model (pwsys.load(...)) to vary "
                             "its parameters")
    if parameter not in names:
        raise ParameterError(f"unknown parameter '{parameter}' (parameters: "
                             f"{', '.join(names)})")
    if parameter in fixed:
        raise ParameterError(f"parameter '{parameter}' is continued and fixed at once")
    lo, hi = float(lo), float(hi)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ParameterError(f"the range of '{parameter}' must be finite with A < B, not "
                             f"[{lo:g}, {hi:g}]")
    if not (0 < step <= max_step) or max_points < 2:
        raise ParameterError("need 0 < step <= max_step and max_points >= 2")
    options = SimOptions(max_events=max_events)
    if isinstance(start, PeriodicOrbit):
        orbit = start
        lam0 = float(orbit.parameters[parameter])
    else:
        lam0 = lo if start is None else float(start)
        orbit = steady_state(model, params={**fixed, parameter: lam0}, n_max=n_max, tol=tol,
                             options=options)
    if not lo <= lam0 <= hi:
        raise ParameterError(f"the start {parameter}={lam0:g} is outside [{lo:g}, {hi:g}]")
    if not orbit.converged:
        raise SimulationError(f"no periodic orbit to start from at {parameter}={lam0:g}: "
                              f"{orbit.message}")
    prob = _Shooting(model, parameter, fixed, orbit.periods or 1, tol, options)
    nm0 = prob.numeric(lam0)
    st = nm0.structure
    x0 = np.asarray(orbit.x0, dtype=float)
    m0 = st.mode_index(orbit.mode0)
    size = np.array([max(abs(orbit.outputs[s].max), abs(orbit.outputs[s].min))
                     for s in st.state_names])
    # A state's scale is its size on the start orbit, at least 1e-3 of the largest (a
    # held state, the slip speed in stick, would otherwise rule the arclength).
    scale = np.append(np.maximum(size, 1e-3 * max(1e-12, float(size.max()))), hi - lo)
    tracer = _Tracer(prob, scale, lo, hi, max_points, step, max_step, progress)
    first = tracer.correct_at(x0, m0, lam0)
    result = ContinuationResult(model=st.name, parameter=parameter, fixed=fixed,
                                units=dict(st.units), state_names=st.state_names)
    e_lam = np.zeros(len(x0) + 1)
    e_lam[-1] = 1.0
    ways = ((+1.0, e_lam),) if lam0 <= lo else ((-1.0, -e_lam),) if lam0 >= hi else \
        ((+1.0, e_lam), (-1.0, -e_lam))
    _follow(tracer, first, ways, result)
    # Branch switching: the period-2n branch born at each period doubling of branch 0.
    for sp_point in [p for k, p in tracer.located if k == "period_doubling"]:
        if any(b.periods == 2 * prob.n and min(abs(q.value - sp_point.lam) for q in b.points)
               <= 1e-6 * (hi - lo) for b in result.branches[1:]):
            continue  # a doubled branch already traced joins this doubling too
        doubled = _Shooting(model, parameter, fixed, 2 * prob.n, tol, options)
        twice = _Tracer(doubled, scale, lo, hi, max_points, step, max_step, None)
        start2 = twice.doubling_start(sp_point)
        if start2 is None:
            continue
        orient = (start2.u - sp_point.u) * twice.W
        _follow(twice, start2, ((+1.0, orient / np.linalg.norm(orient)),), result,
                born=f"born at the period doubling at {parameter}={sp_point.lam:.12g}")
    return result


def _follow(tracer: _Tracer, first: _Point, ways: tuple, result: ContinuationResult,
            born: str = "") -> None:
    """Trace a branch from ``first`` each way of ``ways`` (``(sign, orientation)``; the
    negative way is reversed before the start) and add it and its special points."""
    prob = tracer.prob
    parameter = prob.parameter
    halves = [(sign, *tracer.trace(first, orient)) for sign, orient in ways]
    words = [f"toward {'larger' if o[-1] > 0 else 'smaller'} {parameter}" if o[-1] != 0
             else "away from the start" for _, o in ways]
    back = next((h for h in halves if h[0] < 0), (-1.0, [first], [], ""))
    fwd = next((h for h in halves if h[0] > 0), (+1.0, [first], [], ""))
    nb = len(back[1])
    ordered = list(reversed(back[1][1:])) + [first] + fwd[1][1:]
    # A special point between the k-1-th and k-th point of a half gets the index, in the
    # branch, of the point after it.
    specials = [(nb - k, t, d, p) for k, t, d, p in back[2]] + \
               [(nb - 1 + k, t, d, p) for k, t, d, p in fwd[2]]
    ends = [f"{w}: {h[3]}" for w, h in zip(words, halves, strict=True)]
    bid = len(result.branches)
    branch = Branch(id=bid, periods=prob.n, message="; ".join(([born] if born else []) + ends))
    # The reported orbits' complete models, packed a block at a time (a block's arrays
    # are a few MB; a whole long branch's would be GB).
    for lo in range(0, len(ordered), REPORT_BLOCK):
        block = ordered[lo:lo + REPORT_BLOCK]
        prob.prepare_reports(block)
        branch.points.extend(tracer.sweep_point(p) for p in block)
    prob.prepare_reports([p for *_, p in specials])
    result.branches.append(branch)
    for index, kind, detail, p in sorted(specials, key=lambda s: s[3].lam):
        orb = tracer.orbit(p)
        result.special_points.append(SpecialPoint(
            type=kind, value=float(p.lam), branch=bid, index=int(index), detail=detail,
            floquet_multipliers=[[float(m.real), float(m.imag)]
                                 for m in orb.floquet_multipliers],
            x0=orb.x0.tolist(), mode0=orb.mode0, t0=float(orb.t0),
            period=float(orb.period or prob.n * orb.forcing_period), periods=prob.n,
            stable=orb.stable,
            outputs={k: v.as_dict() for k, v in orb.outputs.items()}))
        tracer.located.append((kind, p))


def canonical(sequence: tuple[str, ...]) -> tuple[str, ...]:
    """The transition sequence of an orbit up to rotation (the phase ``t0`` may fall
    anywhere in it): its lexicographically least rotation."""
    if not sequence:
        return ()
    seq = tuple(sequence)
    return min(seq[k:] + seq[:k] for k in range(len(seq)))


class _Tracer:
    """Predictor-corrector steps along one branch, with the special points between them."""

    def __init__(self, prob: _Shooting, scale: np.ndarray, lo: float, hi: float,
                 max_points: int, step: float, max_step: float,
                 progress: Callable[[float], None] | None):
        self.prob, self.W = prob, 1.0 / scale
        self.lo, self.hi = lo, hi
        self.max_points, self.step, self.max_step = max_points, step, max_step
        self.progress = progress
        self.seen = (np.inf, -np.inf)
        self.located: list[tuple[str, _Point]] = []  # special points of the branches

    # ---------------------------------------------------------------- one point
    def correct_at(self, x: np.ndarray, mode: int, lam: float) -> _Point:
        """Newton at a fixed parameter value (:func:`~.shooting.newton`): the start, a
        switch of the phase mode, and the steps away from folds (:meth:`correct`)."""
        prob = self.prob
        pm = prob.pmap(lam)
        r = newton(pm, x, mode, prob.n, prob.tol, MAX_CORRECTOR, pm.cyclic)
        if not r.converged or r.image is None:
            raise SimulationError(f"no periodic orbit converged at {prob.parameter}={lam:g}")
        return self._finish(_Point(r.x, lam, r.mode, r.image, r.iterations,
                                   t0=r.image.record.t0))

    def correct(self, base: _Point, s: float, natural: bool | None = None
                ) -> _Point | None:
        """The orbit at arclength ``s`` from ``base`` along its tangent (None: Newton
        did not converge, or the phase point changed mode and the orbit there is
        reached at fixed parameter instead): corrected at the predictor's parameter
        value if ``natural`` (by default where :meth:`_natural` says ``base`` is far
        from a fold), else on the arclength condition's hyperplane."""
        prob = self.prob
        prob.t0 = base.t0
        W, tau = self.W, base.tau
        u = base.u + s * tau / W
        x, lam, mode = u[:-1].copy(), float(u[-1]), base.mode

        def far(x: np.ndarray, lam: float, steps: float) -> bool:
            """Whether ``(x, lam)`` lies more than ``steps`` steps from the predictor."""
            return not float(np.linalg.norm((np.append(x, lam) - u) * W)) <= steps * abs(s)

        if self._natural(base) if natural is None else natural:
            # Far from a fold the orbit at the predictor's parameter value is isolated:
            # Newton there needs no parameter derivative, and its model serves every
            # iteration.
            try:
                p = self.correct_at(x, mode, lam)
            except (SimulationError, ParameterError):
                return None
            if far(p.x, p.lam, REACH):
                return None
            p.natural = True
            return p
        f_lam = None  # dP/dlam at the predictor, a chord for the whole corrector
        history: list[float] = []
        for it in range(1, MAX_CORRECTOR + 1):
            if far(x, lam, 10.0 * REACH):
                return None  # Newton is running away from the step
            try:
                img = prob.image(x, mode, lam)
            except (SimulationError, ParameterError):
                return None
            if img.mode != mode:
                if abs(lam - float(u[-1])) * W[-1] > REACH * abs(s):
                    return None  # (a phase-mode switch far from the predictor: no step)
                try:
                    return self.correct_at(img.x, img.mode, lam)
                except SimulationError:
                    return None
            res = residual(x, img)
            if res <= prob.tol:
                # Newton may land on another part of the branch, far along the hyperplane
                # of the arclength condition: not a step, the step is shortened instead.
                if far(x, lam, REACH):
                    return None
                return self._finish(_Point(x, lam, mode, img, it, t0=base.t0))
            history.append(res)
            if len(history) >= 4 and res > 0.5 * min(history[:-3]):
                return None
            if f_lam is None:
                try:
                    f_lam = prob.dlam(x, mode, lam, img)
                except (SimulationError, ParameterError):
                    return None
            n = len(x)
            # G = [P(x) - x on the active states (0 on the held ones); the arclength
            # condition]; Newton: A du = -G.
            A = np.vstack([prob.system(x, img, f_lam), tau * W])
            G = np.append(np.where(img.active, img.x - x, 0.0),
                          float(np.dot(tau * W, np.append(x, lam) - base.u)) - s)
            try:
                du = np.linalg.solve(A, -G)
            except np.linalg.LinAlgError:
                return None
            if not np.all(np.isfinite(du)):
                return None
            x = x + du[:n]
            lam = lam + float(du[n])
        return None

    def _finish(self, p: _Point) -> _Point:
        """A corrected point with its Floquet multipliers."""
        mults, _ = p.image.stability
        p.mults = mults
        return p

    def tangent(self, p: _Point, previous: np.ndarray) -> np.ndarray:
        """Unit tangent at ``p`` in scaled unknowns, turned like ``previous``."""
        prob = self.prob
        prob.t0 = p.t0
        f_lam = prob.dlam(p.x, p.mode, p.lam, p.image)
        A = prob.system(p.x, p.image, f_lam)  # n x (n+1), in unscaled unknowns
        As = A / self.W  # columns in scaled unknowns
        M = np.vstack([As, previous])
        rhs = np.zeros(len(previous))
        rhs[-1] = 1.0
        try:
            t = np.linalg.solve(M, rhs)
        except np.linalg.LinAlgError:
            t = np.linalg.lstsq(M, rhs, rcond=None)[0]
        t /= np.linalg.norm(t)
        return t if float(np.dot(t, previous)) >= 0 else -t

    def _tangent_along(self, pts: list[_Point], p: _Point) -> np.ndarray:
        """The tangent at ``p``, the point after ``pts``: away from folds, where the last
        two points and ``p`` were all corrected at a fixed parameter value (no multiplier
        near +1) on one section, the derivative of the quadratic through the three (in
        the chord length; its error is second order in the steps, as a predictor needs);
        else :meth:`tangent`, which costs a map at another parameter value."""
        a, b = pts[-2:] if len(pts) >= 2 else (None, pts[-1])
        if a is None or not all(self._natural(q) for q in (a, b, p)) \
                or not a.t0 == b.t0 == p.t0 or not a.mode == b.mode == p.mode \
                or not self.sequence(a) == self.sequence(b) == self.sequence(p):
            return self.tangent(p, b.tau)  # (a fold near, or a corner of the branch)
        W = self.W
        u0, u1, u2 = a.u * W, b.u * W, p.u * W
        h1, h2 = float(np.linalg.norm(u1 - u0)), float(np.linalg.norm(u2 - u1))
        if not (h1 > 0 and h2 > 0):
            return self.tangent(p, b.tau)
        t = (u2 * (2 * h2 + h1) / (h2 * (h1 + h2)) - u1 * (h1 + h2) / (h1 * h2)
             + u0 * h2 / (h1 * (h1 + h2)))
        t /= np.linalg.norm(t)
        p.estimated = True
        return t if float(np.dot(t, b.tau)) >= 0 else -t

    def _arclength(self, a: _Point, b: _Point, natural: bool) -> float:
        """The step ``s`` from ``a`` at which :meth:`correct` gives ``b``'s orbit: in
        the parameter if the corrector holds it at the predictor's value (``natural``),
        else along ``a``'s tangent (the arclength condition)."""
        tau, W = a.tau, self.W
        if natural and tau[-1] != 0.0:
            return float((b.lam - a.lam) * W[-1] / tau[-1])
        return float(np.dot(tau, (b.u - a.u) * W))

    @staticmethod
    def _natural(p: _Point) -> bool:
        """Whether ``p``'s orbit is isolated at its parameter value with room: no Floquet
        multiplier within :data:`NATURAL_GAP` of +1 (no fold near)."""
        mu = p.mults
        return mu is not None and bool(mu.size) and \
            min(abs(m - 1.0) for m in mu.tolist()) >= NATURAL_GAP

    # ---------------------------------------------------------------- the branch
    def trace(self, first: _Point, orient: np.ndarray
              ) -> tuple[list[_Point], list[tuple[int, str, str, _Point]], str]:
        """Points from ``first`` along the tangent turned like ``orient`` (scaled unknowns),
        and special points ``(index, type, detail, point)``."""
        prob = self.prob
        cur = _Point(first.x, first.lam, first.mode, first.image, first.iterations,
                     mults=first.mults, t0=first.t0)
        cur.tau = self.tangent(cur, orient)
        pts = [cur]
        specials: list[tuple[int, str, str, _Point]] = []
        h = self.step
        why = f"{self.max_points} points (max_points)"
        while len(pts) < self.max_points:
            nxt = self.correct(cur, h)
            if nxt is None and cur.estimated:
                # A step failed along the quadratic's tangent: not shorter, along the
                # tangent itself first.
                cur.estimated = False
                try:
                    cur.tau = self.tangent(cur, cur.tau)
                except (SimulationError, ParameterError):
                    pass
                continue
            if nxt is None and self._natural(cur):
                # No orbit at the predictor's parameter value: the branch may turn back at
                # a corner (a non-smooth fold has no multiplier near +1), which the
                # arclength condition goes round.
                nxt = self.correct(cur, h, natural=False)
            if nxt is None:
                h /= 2
                if h < MIN_STEP:
                    graze = self._grazing_end(pts)
                    if graze is not None:
                        specials.append((len(pts), "grazing", graze[0], graze[1]))
                        why = (f"a grazing point at {prob.parameter}={graze[1].lam:.12g} "
                               f"({graze[0]} touches zero): no orbit of the new transition "
                               "sequence continues from it (beyond it the motion may be "
                               "of another period or not periodic)")
                    else:
                        why = (f"no orbit could be continued beyond {prob.parameter}="
                               f"{cur.lam:.10g} (the step fell below {MIN_STEP:g}; the "
                               "period map is not smooth there)")
                    break
                continue
            try:
                nxt.tau = self._tangent_along(pts, nxt)
            except (SimulationError, ParameterError):
                h /= 2
                continue
            if float(np.dot(nxt.tau, cur.tau)) < TURN and h > 100 * MIN_STEP:
                h /= 2  # a sharp turn: too long a step (or another branch); go shorter
                continue
            if not self.lo <= nxt.lam <= self.hi:
                end = self._clip(cur, nxt)
                if end is not None:
                    specials.extend((len(pts), t, d, p) for t, d, p in self.watch(cur, end))
                    pts.append(end)
                why = f"the end of the range at {prob.parameter}={pts[-1].lam:.10g}"
                break
            specials.extend((len(pts), t, d, p) for t, d, p in self.watch(cur, nxt))
            prev_tau = cur.tau
            nxt = self._reseat(nxt)
            pts.append(nxt)
            cur = nxt
            self._rescale(cur)
            touch = self._grazing_approach(pts)
            if touch is not None:
                specials.append((len(pts), "grazing", touch[0], touch[1]))
                why = (f"a grazing point at {prob.parameter}={touch[1].lam:.12g} "
                       f"({touch[0]} is crossed ever more slowly: the transition vanishes "
                       "there)")
                break
            if self.progress:  # the share of the range the branch has covered
                self.seen = (min(self.seen[0], cur.lam), max(self.seen[1], cur.lam))
                self.progress((self.seen[1] - self.seen[0]) / (self.hi - self.lo))
            # Longer steps where Newton converged quickly and the branch is nearly straight
            # (a step that turns the tangent further would draw the branch as a polygon).
            grow = 1.5 if float(np.dot(nxt.tau, prev_tau)) >= GROW_TURN else 1.0
            h = min(self.max_step, h * (grow if nxt.iterations <= 3 else
                                        1.0 if nxt.iterations <= 6 else 0.5))
        return pts, specials, why

    def _rescale(self, p: _Point) -> None:
        """Grow the states' scales to the largest start states met on the branch (a
        response that grows along the branch would otherwise make every step short in
        the parameter), keeping ``p``'s tangent as a direction."""
        size = np.abs(p.x)
        scale = 1.0 / self.W[:-1]
        grown = np.maximum(scale, np.maximum(size, 1e-3 * max(1e-12, float(size.max()))))
        if np.all(grown <= 1.05 * scale):
            return
        direction = p.tau / self.W  # in unscaled unknowns
        self.W = np.append(1.0 / grown, self.W[-1])
        t = direction * self.W
        p.tau = t / np.linalg.norm(t)

    def _reseat(self, p: _Point) -> _Point:
        """``p``, or the same orbit on another section if a transition comes within
        :data:`SECTION_GAP` of a period of the section: there the start state would flip
        between modes from one step to the next. The new section is the middle of the
        longest time between transitions."""
        rec = p.image.record
        span = self.prob.n * rec.model.forcing_period()
        if not len(rec.tr_t):
            return p
        phase = np.sort((rec.tr_t - p.t0) % span)
        if min(phase[0], span - phase[-1]) >= SECTION_GAP * span:
            return p
        gaps = np.append(np.diff(phase), phase[0] + span - phase[-1])
        k = int(np.argmax(gaps))
        shift = (phase[k] + 0.5 * gaps[k]) % span
        prob = self.prob
        prob.t0 = p.t0
        run = prob.pmap(p.lam).runner.run(p.t0, p.t0 + shift, p.x, p.mode, sensitivity=True)
        if not run.completed or run.jacobian is None:
            return p
        # The old tangent carried to the new section: the state part through the flow over
        # the shift, dx' = J dx + (d x'/d lam) dlam (a forward difference): it orients the
        # new tangent, as the old one cannot (its state part is at another phase).
        n = len(p.x)
        old = p.tau / self.W
        d = FD_STEP * max(1.0, abs(p.lam))
        try:
            other = prob.pmap(p.lam + d).runner.run(p.t0, p.t0 + shift, p.x, p.mode)
        except (SimulationError, ParameterError):
            return p
        if not other.completed or other.final_mode != run.final_mode:
            return p
        x_lam = (other.final_state - run.final_state) / d
        carried = np.append(run.jacobian[:n, :n] @ old[:n] + x_lam * old[n], old[n]) * self.W
        prob.t0 = p.t0 + shift
        try:
            q = self.correct_at(run.final_state, run.final_mode, p.lam)
            q.tau = self.tangent(q, carried / np.linalg.norm(carried))
        except (SimulationError, ParameterError):
            prob.t0 = p.t0
            return p
        return q

    def _clip(self, cur: _Point, nxt: _Point) -> _Point | None:
        """The orbit at the end of the range between ``cur`` (inside) and ``nxt``."""
        bound = self.hi if nxt.lam > self.hi else self.lo
        self.prob.t0 = cur.t0
        guess = cur.x + (nxt.x - cur.x) * (bound - cur.lam) / (nxt.lam - cur.lam) \
            if nxt.mode == cur.mode else cur.x
        try:
            end = self.correct_at(guess, cur.mode, bound)
            end.tau = self.tangent(end, cur.tau)
        except (SimulationError, ParameterError):
            return None
        return end

    # ---------------------------------------------------------------- special points
    def watch(self, a: _Point, b: _Point) -> list[tuple[str, str, _Point]]:
        """The special points between consecutive points ``a`` and ``b``."""
        found = []
        start, natural = a, b.natural
        for _ in range(MAX_CHANGES):  # (a step may cross several changes of sequence)
            if self.sequence(start) == self.sequence(b):
                break
            kind, detail, last, first = self._sequence_change(start, b, natural)
            # (changes that coincide to the locating accuracy, as two symmetric stops
            # appearing at once do up to rounding, are one special point)
            if not found or abs(last.lam - found[-1][2].lam) > SAME_CHANGE * abs(b.lam - a.lam):
                found.append((kind, detail, last))
            if first is b or self.sequence(first) == self.sequence(b):
                break
            # The first orbit of the new sequence is not yet ``b``'s: go on from it.
            try:
                first.tau = self.tangent(first, start.tau)
            except (SimulationError, ParameterError):
                break
            start, natural = first, self._natural(first)
        # (A fold can share a step with a change of sequence: the smooth tests run too, and
        # what they locate counts only with its multiplier there.)
        for kind, test in (("fold", self._fold_test), ("period_doubling", self._pd_test),
                           ("torus", self._torus_test)):
            fa, fb = test(a), test(b)
            if fa is None or fb is None or not fa * fb < 0:
                continue
            p = self._locate(a, b, test, fa, b.natural)
            if p is not None and self._smooth_bifurcation(kind, p):
                found.append((kind, "", p))
        return found

    @staticmethod
    def _smooth_bifurcation(kind: str, p: _Point) -> bool:
        """Whether the located point has the multiplier its bifurcation needs: a test
        function also changes sign where the map is not smooth (the branch turning at a
        corner, multipliers jumping across -1 at a grazing), and that is no fold or
        period doubling."""
        mu = p.mults if p.mults is not None else np.zeros(0)
        if kind == "fold":
            near = np.abs(mu - 1.0)
        elif kind == "period_doubling":
            near = np.abs(mu + 1.0)
        else:
            near = np.abs(np.abs(mu[np.abs(mu.imag) > 0]) - 1.0)
        return bool(near.size) and float(near.min()) <= SMOOTH_MULTIPLIER

    @staticmethod
    def sequence(p: _Point) -> tuple[str, ...]:
        if p.seq is None:
            rec = p.image.record
            names = rec.model.structure.rule_name
            p.seq = canonical(tuple(names[r] for r in rec.tr_rule.tolist()))
        return p.seq

    @staticmethod
    def _fold_test(p: _Point) -> float:
        return float(p.tau[-1])

    @staticmethod
    def _pd_test(p: _Point) -> float | None:
        if p.mults is None or not p.mults.size:
            return None
        prod = 1.0 + 0.0j
        for m in p.mults.tolist():  # (a few numbers: plain complex arithmetic)
            prod *= 1.0 + m
        return prod.real

    @staticmethod
    def _torus_test(p: _Point) -> float | None:
        if p.mults is None:
            return None
        cplx = [abs(m) for m in p.mults.tolist() if abs(m.imag) > 1e-9 * max(1.0, abs(m))]
        return None if not cplx else max(cplx) - 1.0

    def _at(self, a: _Point, s: float, tangent: bool = True, natural: bool | None = None
            ) -> _Point | None:
        p = self.correct(a, s, natural)
        if p is not None and tangent:
            p.tau = self.tangent(p, a.tau)
        return p

    def _locate(self, a: _Point, b: _Point, test, fa: float, natural: bool
                ) -> _Point | None:
        """Where ``test`` changes sign between ``a`` and ``b``: the Illinois variant of
        regula falsi in the arclength from ``a`` (each trial a corrected orbit, by the
        corrector that made ``b``: ``natural``, at a fixed parameter value)."""
        s_b = self._arclength(a, b, natural)
        s0, f0, s1, f1 = 0.0, fa, s_b, test(b)
        best, best_f = b, abs(f1)
        for _ in range(60):
            s = s1 - f1 * (s1 - s0) / (f1 - f0) if f1 != f0 else 0.5 * (s0 + s1)
            if not min(s0, s1) < s < max(s0, s1):
                s = 0.5 * (s0 + s1)
            p = self._at(a, s, natural=natural)
            f = None if p is None else test(p)
            if f is None:
                return best
            if abs(f) <= best_f:
                best, best_f = p, abs(f)
            if f == 0.0:
                return p
            if f * f1 < 0:
                s0, f0 = s1, f1
            else:
                f0 /= 2  # Illinois: the end that stays is pulled toward zero
            s1, f1 = s, f
            if abs(s1 - s0) <= LOCATE_TOL * abs(s_b):
                break
        return best

    def _sequence_change(self, a: _Point, b: _Point, natural: bool
                         ) -> tuple[str, str, _Point, _Point]:
        """Locate and classify the change of the transition sequence between ``a`` and
        ``b``: bisection in arclength (trials by the corrector ``natural`` says, as in
        :meth:`_locate`) between the last orbit with ``a``'s sequence and the first that
        has not (another sequence, or no orbit). Returns the kind, its detail, the last
        orbit of ``a``'s sequence (the special point) and the first of another (``b`` if
        no trial had one)."""
        seq_a = self.sequence(a)
        s_b = self._arclength(a, b, natural)
        lo_s, hi_s = 0.0, s_b
        last_a, first_b = a, b
        for _ in range(80):
            if abs(hi_s - lo_s) <= LOCATE_TOL * abs(s_b):
                break
            s = 0.5 * (lo_s + hi_s)
            p = self._at(a, s, tangent=False, natural=natural)
            if p is not None and self.sequence(p) == seq_a:
                lo_s, last_a = s, p
            else:
                hi_s = s
                if p is not None:
                    first_b = p
        kind, detail = self._classify(last_a, first_b)
        return kind, detail, last_a, first_b

    def _classify(self, a: _Point, b: _Point) -> tuple[str, str]:
        """Grazing (a transition gained or lost crosses its guard at a rate near zero: a
        slip phase born inside a stick phase, an impact at zero speed) or vanishing
        segment (a mode's visit shrinks to zero between transversal crossings: a stick
        phase between slips in opposite directions), from the orbit with more
        transitions at the located point."""
        rich = a if len(a.image.record.tr_t) >= len(b.image.record.tr_t) else b
        rec = rich.image.record
        st = rec.model.structure
        slow_rate, slow = self.slowest_crossing(rich)
        # Mode visits of the orbit: between consecutive transitions, cyclically.
        span = self.prob.n * rec.model.forcing_period()
        t = rec.tr_t
        short_frac, short_mode = np.inf, ""
        if len(t) >= 2:
            dur = np.append(np.diff(t), t[0] + span - t[-1])
            k = int(np.argmin(dur))
            short_frac = float(dur[k] / span)
            short_mode = st.mode_names[int(st.rule_target[int(rec.tr_rule[k])])]
        if slow_rate <= GRAZING_RATE or not short_frac <= GRAZING_RATE:
            return "grazing", slow
        return "vanishing_segment", short_mode

    def closest_guard(self, p: _Point) -> tuple[float, str, tuple[int, int, int]]:
        """The guard the orbit comes closest to without crossing it: ``(psi, name, key)``,
        ``psi`` its distance to zero relative to its range on the orbit (negative: not
        reached; zero at grazing).

        A guard the orbit crosses counts too, where it comes close elsewhere (the second
        peak of a period-2 impacting orbit): its nearest approach away from its
        crossings (:meth:`_near_touch`)."""
        rec = p.image.record
        st = rec.model.structure
        t1 = rec.t0 + self.prob.n * rec.model.forcing_period()
        ext = guard_extrema(rec.model, rec.seg_t, rec.seg_mode, rec.seg_z, rec.t0, t1)
        crossed = {(int(st.rule_source[r]), int(st.rule_guard[r])) for r in rec.tr_rule}
        best = (-np.inf, "", (-1, -1, 0))
        for r in range(len(st.rule_source)):
            m, g, d = int(st.rule_source[r]), int(st.rule_guard[r]), int(st.rule_direction[r])
            if g >= st.n_guards[m] or not np.isfinite(ext[m, g, 0]):
                continue
            top, bot = ext[m, g]
            size = max(abs(top), abs(bot), top - bot) + 1e-300
            rising = d == RISING or (d != FALLING and top < 0)
            if (m, g) in crossed:
                near = self._near_touch(rec, t1, m, g, 1.0 if rising else -1.0)
                if near is None:
                    continue
                psi = near / size
            else:
                psi = top / size if rising else -bot / size
            if psi > best[0]:
                best = (float(psi), f"{st.mode_names[m]}: {st.guard_text[m][g]}", (m, g, d))
        return best

    @staticmethod
    def _near_touch(rec: Any, t1: float, m: int, g: int, side: float) -> float | None:
        """The guard ``g`` of mode ``m`` at its nearest approach to zero from below
        (``side`` 1; from above: -1) away from where the orbit crosses it, or None.

        On exact samples of the orbit (:data:`TOUCH_SAMPLES` per forcing period): the
        rise of ``side * g`` into each crossing is not an approach, back to the minimum
        before it; of the other samples in mode ``m`` the highest is refined exactly on
        its neighbours' interval (its extremum there, :func:`guard_extrema`), which holds
        no transition."""
        model = rec.model
        per = model.forcing_period()
        count = max(16, int(np.ceil((t1 - rec.t0) / per * TOUCH_SAMPLES)))
        t = rec.t0 + (t1 - rec.t0) * np.arange(count) / count
        Z, modes = segment_states(model, rec.seg_t, rec.seg_mode, rec.seg_z, t)
        y = side * (Z @ model.guards[0, m, g])
        mine = modes == m
        st = model.structure
        # Samples in the rise into a crossing of this guard and in the fall after it
        # (back from the crossing while the guard falls, on from it while it falls;
        # cyclically: the orbit is periodic).
        out = ~mine
        for tc, r in zip(rec.tr_t.tolist(), rec.tr_rule.tolist(), strict=True):
            if int(st.rule_source[r]) != m or int(st.rule_guard[r]) != g:
                continue
            after = int(np.searchsorted(t, tc, side="right"))
            for i, step in (((after - 1) % count, -1), (after % count, 1)):
                for _ in range(count):
                    out[i] = True
                    j = (i + step) % count
                    if not y[j] < y[i]:
                        break
                    i = j
        free = np.flatnonzero(~out)
        if not free.size:
            return None
        i = int(free[np.argmax(y[free])])
        lo, hi = t[i - 1] if i else t[i], t[i + 1] if i + 1 < count else t1
        if np.any((rec.tr_t > lo) & (rec.tr_t < hi)):
            return float(y[i])
        ext = guard_extrema(model, rec.seg_t, rec.seg_mode, rec.seg_z, lo, hi)[m, g]
        return float(ext[0] if side > 0 else -ext[1])

    def slowest_crossing(self, p: _Point) -> tuple[float, str]:
        """The orbit's transition crossing its guard most slowly, and the guard: its rate
        ``|g'|`` relative to ``omega sum_j |g_j| A_j`` (the forcing's angular frequency
        times the guard's terms at the orbit's amplitudes ``A_j = max |z_j|``; zero: the
        guard is tangent to the orbit). The amplitudes, not the state at the crossing: a
        guard ``v`` is zero there with all its terms."""
        rec = p.image.record
        if not len(rec.tr_rule):
            return np.inf, ""
        st = rec.model.structure
        M, G = rec.model.M[0], rec.model.guards[0]
        omega = 2 * np.pi / rec.model.forcing_period()
        amp = np.maximum(np.abs(rec.seg_z).max(axis=0), np.abs(rec.tr_zb).max(axis=0))
        src, g = st.rule_source[rec.tr_rule], st.rule_guard[rec.tr_rule]
        rows = G[src, g]  # each transition's guard row, and its rate there:
        rates = np.abs(np.einsum("ij,ijk,ik->i", rows, M[src], rec.tr_zb)) / (
            omega * (np.abs(rows) @ amp) + 1e-300)
        k = int(np.argmin(rates))
        return float(rates[k]), f"{st.mode_names[src[k]]}: {st.guard_text[src[k]][g[k]]}"

    def _grazing_approach(self, pts: list[_Point]) -> tuple[str, _Point] | None:
        """If the branch runs into a grazing point from the side where a transition is
        taken (its crossing rate going to zero, like the square root of the distance),
        that point: the zero of the squared rate, extrapolated along the branch."""
        if len(pts) < 2:
            return None
        r1, name = self.slowest_crossing(pts[-1])
        if not r1 <= GRAZING_RATE:
            return None
        r0, name0 = self.slowest_crossing(pts[-2])
        if name0 != name or not r0 > r1:
            return None
        # Closer and closer orbits at fixed parameter (ten times closer each), the zero
        # re-extrapolated from the last two: the error shrinks with the square of the
        # distance.
        (la, ra), (lb, rb), b = (pts[-2].lam, r0), (pts[-1].lam, r1), pts[-1]
        self.prob.t0 = b.t0
        lam = lb - rb**2 * (lb - la) / (rb**2 - ra**2)
        for _ in range(30):
            try:
                p = self.correct_at(b.x, b.mode, lam + 0.1 * (lb - lam))
            except (SimulationError, ParameterError):
                break
            r, nm = self.slowest_crossing(p)
            if nm != name or not r < rb:
                break
            (la, ra), (lb, rb), b = (lb, rb), (p.lam, r), p
            new = lb - rb**2 * (lb - la) / (rb**2 - ra**2)
            done = abs(new - lam) <= LOCATE_TOL * max(1.0, abs(new))
            lam = new
            if done:
                break
        # The grazing orbit itself, from the other side: the orbit without the transition
        # whose distance to the guard goes to zero (smooth there), by secant steps in the
        # parameter from the extrapolated point.
        at = self._touch_from_free(b, lam, name)
        if at is None:
            at = _Point(b.x, lam, b.mode, b.image, b.iterations, b.tau, b.mults, b.t0)
        at.tau = b.tau
        return name, at

    def _touch_from_free(self, b: _Point, lam: float, name: str) -> _Point | None:
        """The orbit touching guard ``name`` near ``lam``, reached from orbits that do not
        cross it (``b``: a nearby orbit that does)."""
        away = 1.0 if lam >= b.lam else -1.0
        self.prob.t0 = b.t0
        pts = []
        for trial in (lam, lam + away * 1e-6 * (self.hi - self.lo)):
            try:
                p = self.correct_at(b.x if not pts else pts[-1][0].x, b.mode, trial)
            except (SimulationError, ParameterError):
                return None
            psi, nm, _ = self.closest_guard(p)
            if nm != name or not psi < 0:
                return None
            pts.append((p, psi))
        (p0, f0), (p1, f1) = pts
        crossed = np.inf * -away  # nearest parameter known to cross the guard
        for _ in range(40):
            if f1 == f0:
                break
            new = p1.lam - f1 * (p1.lam - p0.lam) / (f1 - f0)
            if (new - crossed) * away <= 0:
                new = 0.5 * (p1.lam + crossed)
            try:
                p = self.correct_at(p1.x, p1.mode, new)
                psi, nm, _ = self.closest_guard(p)
            except (SimulationError, ParameterError):
                p, nm = None, ""
            if p is None or nm != name or psi > 0:
                crossed = new
                continue
            (p0, f0), (p1, f1) = (p1, f1), (p, psi)
            if abs(f1) <= LOCATE_TOL or abs(p1.lam - p0.lam) <= LOCATE_TOL * max(
                    1.0, abs(p1.lam)):
                break
        return p1

    def _grazing_end(self, pts: list[_Point]) -> tuple[str, _Point] | None:
        """If the branch ends where its orbit touches a guard, that grazing point, located
        by secant steps on the guard's distance along the branch."""
        cur = pts[-1]
        psi1, name, key = self.closest_guard(cur)
        if not -NEAR_GRAZING <= psi1 <= 0 or len(pts) < 2:
            return None
        prev = pts[-2]
        s0 = self._arclength(cur, prev, self._natural(cur))
        psi0 = self.closest_guard(prev)[0]
        s1, best = 0.0, cur
        beyond = np.inf  # the least s known to be past the grazing point
        for _ in range(40):
            if psi1 == psi0:
                break
            s = s1 - psi1 * (s1 - s0) / (psi1 - psi0)
            if not s < beyond:
                s = 0.5 * (s1 + beyond)
            p = self._at(cur, s)
            psi = None if p is None else self.closest_guard(p)
            if psi is None or psi[2] != key or psi[0] > 0:
                beyond = s
                continue
            s0, psi0, s1, psi1, best = s1, psi1, s, psi[0], p
            if abs(psi1) <= LOCATE_TOL or abs(s1 - s0) <= LOCATE_TOL * abs(self.step):
                break
        if abs(psi1) > GRAZING_MARGIN:
            best = self._graze_by_extrapolation(best, prev, key) or best
        return name, best

    def _graze_by_extrapolation(self, b: _Point, a: _Point, key: tuple[int, int, int]
                                ) -> _Point | None:
        """The orbit at the guard distance ``-GRAZING_MARGIN``, from the last two orbits
        ``a``, ``b`` before a grazing point that corrector steps cannot reach (near the
        tangency Newton's iterates cross the guard, where the map's Jacobian is
        unbounded): the parameter and the state extrapolated linearly in the distance,
        which is smooth on this side, then Newton at that parameter (its start is already
        within rounding of the orbit)."""
        psi_b, psi_a = self.closest_guard(b)[0], self.closest_guard(a)[0]
        if not psi_a < psi_b < 0 or b.mode != a.mode:
            return None
        r = (-GRAZING_MARGIN - psi_b) / (psi_b - psi_a)
        self.prob.t0 = b.t0
        try:
            p = self.correct_at(b.x + r * (b.x - a.x), b.mode, b.lam + r * (b.lam - a.lam))
        except (SimulationError, ParameterError):
            return None
        psi = self.closest_guard(p)
        if psi[2] != key or not psi_b < psi[0] <= 0:
            return None
        p.tau = b.tau
        return p

    def doubling_start(self, pd: _Point) -> _Point | None:
        """The first orbit of the doubled branch born at the period doubling ``pd`` (a point
        of the single branch; this tracer's map is twice as long): a corrector step of
        :data:`SWITCH_STEP` along the eigenvector of the multiplier -1, away from the
        single orbit (a fixed point of the doubled map too)."""
        prob = self.prob
        prob.t0 = pd.t0
        J, act = pd.image.jacobian, pd.image.active
        if J is None or not act.any():
            return None
        idx = np.flatnonzero(act)
        w, vecs = np.linalg.eig(J[np.ix_(idx, idx)])
        k = int(np.argmin(np.abs(w + 1.0)))
        if abs(w[k] + 1.0) > 1e-3:
            return None
        v = np.zeros(len(pd.x) + 1)
        v[idx] = vecs[:, k].real
        t = v * self.W
        if not np.linalg.norm(t) > 0:
            return None
        try:
            img = prob.image(pd.x, pd.mode, pd.lam)
        except (SimulationError, ParameterError):
            return None
        base = _Point(pd.x, pd.lam, pd.mode, img, 0, tau=t / np.linalg.norm(t), t0=pd.t0)
        for s in (SWITCH_STEP, -SWITCH_STEP):
            p = self.correct(base, s)
            if p is None:
                continue
            try:  # the orbit of the single branch is a fixed point of the doubled map too
                half = prob.pmap(p.lam)(p.x, p.mode, prob.n // 2, False)
            except (SimulationError, ParameterError):
                continue
            if half.ok and residual(p.x, half) > 1e3 * prob.tol:
                p.tau = self.tangent(p, base.tau)
                return p
        return None

    # ---------------------------------------------------------------- results
    def orbit(self, p: _Point) -> PeriodicOrbit:
        """The orbit of ``p`` as results report it: at the model's own phase (its initial
        time, modulo the forcing period), whatever section the branch was traced on, so
        that ``x0``/``mode0`` serve as a guess or a start like any steady state's."""
        orb = p.orbit
        if orb is None:
            prob = self.prob
            nm = prob.numeric(p.lam)
            prob.t0 = p.t0
            x, mode, img = p.x, p.mode, p.image
            T = nm.forcing_period()
            shift = (nm.structure.t0 - p.t0) % T
            if 1e-12 * T < shift < T * (1 - 1e-12):
                run = prob.pmap(p.lam).runner.run(p.t0, p.t0 + shift, p.x, p.mode)
                if run.completed:
                    prob.t0 = p.t0 + shift
                    try:
                        img = prob.image(run.final_state, run.final_mode, p.lam)
                        x, mode = run.final_state, run.final_mode
                    except SimulationError:
                        prob.t0, img = p.t0, p.image
            nm, pmap = prob.reported(p.lam)
            orb = build_orbit(nm, pmap, x, mode, prob.n, img, "continuation",
                              p.iterations, 0, residual(x, img), prob.tol)
            p.orbit = orb
        return orb

    def sweep_point(self, p: _Point) -> SweepPoint:
        return SweepPoint.from_orbit(p.lam, self.orbit(p))


__all__ = ["Branch", "ContinuationResult", "SpecialPoint", "canonical", "continuation"]
