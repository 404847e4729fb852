"""Newton on the period map, its active states and the Floquet multipliers.

The period map ``x(t0) -> x(t0 + n T)`` comes from one of two strategies with
the same interface (:class:`PeriodImage`):

* :class:`KernelMap` -- the exact engine, with the exact Jacobian (mode
  exponentials times the saltation matrices of the transitions);
* :class:`SmoothMap` -- ``solve_ivp`` for a non-linear (smoothed) mode, with a
  forward-difference Jacobian.

:func:`newton` is the one Newton iteration on either. Its unknowns are the
*active* states (:func:`active_states`): a cyclic state never enters the
equations, and a state no visited mode moves (the slip speed in pure stick) has
no periodicity condition; the Floquet multipliers are the eigenvalues of the
Jacobian's active block (:func:`floquet`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np
from numba import njit

from ..core.engine import Runner, RunRecord, buffers
from ..core.kernel.linalg import solve
from ..core.kernel.run import COMPLETED, MODE, run
from ..core.numeric import NumericModel
from ..core.options import (
    FAR_BEYOND,
    NEWTON_CAPACITY,
    STEP_BUDGET,
    UNIT_MULTIPLIER,
    SimOptions,
)
from ..core.smooth import integrate, solver_options


@dataclass
class PeriodImage:
    """Where the period map took a start: the end state, its mode and its Jacobian."""

    x: np.ndarray  # (n,) the state after n periods
    mode: int
    jacobian: np.ndarray | None  # (n, n) d x / d x0
    active: np.ndarray  # (n,) bool: states in the periodicity condition
    record: RunRecord | None = None  # the exact run (None for a smoothed map)
    message: str = ""  # why the map failed ("" if it did not)

    @property
    def ok(self) -> bool:
        return not self.message

    @cached_property
    def stability(self) -> tuple[np.ndarray, bool | None]:
        """:func:`floquet` of this map's Jacobian (made once: the corrector and the
        reported orbit read the same map)."""
        return floquet(self.jacobian, self.active)


class PeriodMap(Protocol):
    """``x(t0) -> x(t0 + n T)`` from mode ``mode`` (a strategy of :func:`newton`)."""

    t0: float
    T: float

    def bound(self, deadline: tuple[float, str] | None) -> None:
        """Stop every map after the monotonic time ``deadline[0]``, saying ``deadline[1]``."""

    def __call__(self, x: np.ndarray, mode: int, n: int, sensitivity: bool = True
                 ) -> PeriodImage: ...


def moving_states(model: NumericModel, k: int | None = 0) -> np.ndarray:
    """Per mode, the states its flow changes: shape (n_modes, n), bool, of set ``k``
    (None: of every set, shape (K, n_modes, n); derived for all the sets at once)."""
    every = model.per_set("moving states", _moving)
    return every if k is None else every[k]


def _moving(model: NumericModel) -> np.ndarray:
    st = model.structure
    moving = np.any(model.M[:, :, : st.n, :] != 0, axis=3)
    for m, terms in enumerate(st.nonlinear_terms):
        for i, _ in terms:
            moving[:, m, i] = True
    return moving


@njit(cache=True)
def active_states(moving, cyclic, seg_mode, tr_zb, tr_za, n):
    """States in the periodicity condition: changed by the flow of a mode the run visited
    (``moving[mode]``) or by one of its resets, and not cyclic."""
    act = np.zeros(n, dtype=np.bool_)
    for k in range(seg_mode.shape[0]):
        for i in range(n):
            if moving[seg_mode[k], i]:
                act[i] = True
    for k in range(tr_zb.shape[0]):
        for i in range(n):
            if tr_zb[k, i] != tr_za[k, i]:
                act[i] = True
    for i in range(n):
        if cyclic[i]:
            act[i] = False
    return act


@njit(cache=True)
def periodicity_residual(x, x_end, act):
    """``|P(x) - x| / (1 + |x|)`` on the active states."""
    num, den = 0.0, 0.0
    for i in range(x.shape[0]):
        if act[i]:
            num += (x_end[i] - x[i]) ** 2
            den += x[i] ** 2
    return np.sqrt(num) / (1.0 + np.sqrt(den))


@njit(cache=True)
def newton_step(J, x, x_end, act, cyclic, out):
    """The residual ``|P(x) - x| / (1 + |x|)`` on the active states and, in ``out``,
    the Newton step's next start (``(J - I) dx = x - P(x)`` on the active states; the
    others, not cyclic, take their mapped values). Returns ``(residual, finite)``."""
    n = x.shape[0]
    res = periodicity_residual(x, x_end, act)
    k = 0
    for i in range(n):
        if act[i]:
            k += 1
    idx = np.empty(k, dtype=np.int64)
    q = 0
    for i in range(n):
        if act[i]:
            idx[q] = i
            q += 1
    A = np.empty((k, k))
    r = np.empty(k)
    for a in range(k):
        r[a] = x[idx[a]] - x_end[idx[a]]
        for b in range(k):
            A[a, b] = J[idx[a], idx[b]] - (1.0 if a == b else 0.0)
    dx = solve(A, r) if k else r
    for i in range(n):
        out[i] = x[i] if cyclic[i] else x_end[i]
    finite = True
    for a in range(k):
        if not np.isfinite(dx[a]):
            finite = False
        out[idx[a]] = x[idx[a]] + dx[a]
    return res, finite


# What Newton makes of one map (newton_advance).
STEP, RESTART, CONVERGED, STALLED, SINGULAR, HANDOVER = range(6)


@njit(cache=True)
def newton_advance(J, have_jacobian, x, mode, x_end, mode_end, act, cyclic, tol, history,
                   n_hist, nxt):
    """The one Newton rule: what to do after the map of ``(x, mode)`` ended at
    ``(x_end, mode_end)`` with Jacobian ``J``.

    Returns ``(verdict, residual, n_hist)``. :data:`CONVERGED`: ``x`` is the orbit's
    start. :data:`RESTART`: the map ended in another mode (the orbit's phase ``t0`` lies
    there): go on from the mapped point, in ``nxt``. :data:`STEP`: go on from the Newton
    step's start, in ``nxt``. :data:`STALLED`: the residual has not halved in three
    iterations; :data:`SINGULAR`: the step is not finite, or there is no Jacobian.
    ``history[:n_hist]`` holds the residuals so far (it gains this one).
    """
    res, finite = newton_step(J, x, x_end, act, cyclic, nxt)
    if mode_end != mode:
        for i in range(x.shape[0]):
            nxt[i] = x_end[i]
        history[n_hist] = res
        return RESTART, res, n_hist + 1
    if res <= tol:
        return CONVERGED, res, n_hist
    history[n_hist] = res
    n_hist += 1
    if n_hist >= 4:
        best = history[0]
        for q in range(1, n_hist - 3):
            best = min(best, history[q])
        if res > 0.5 * best:
            return STALLED, res, n_hist
    if not finite or not have_jacobian:
        return SINGULAR, res, n_hist
    return STEP, res, n_hist


@njit(cache=True)
def exact_newton(pm, rs, moving, cyclic, t0, span, x, mode, tol, max_iter, max_events,
                 max_iterations, zeno_events, zeno_window, step_budget, rec, counts, nxt,
                 history, act_out, info):
    """Newton on the exact period map over ``span`` from ``(x, mode)``, compiled: each
    iteration one kernel run with its sensitivity, then :func:`newton_advance`.

    Returns the last verdict; ``x`` holds the start last mapped (the orbit's at
    :data:`CONVERGED`) and ``rec``/``counts``/``rs`` that map's run. A map that does not
    complete in one kernel call (full buffers, the step budget, an event loop, ...) is
    :data:`HANDOVER`: ``x`` is the start it was run from, to be mapped again from
    Python (:class:`~pwsys.core.engine.Runner` grows buffers, reads the clock, says what
    happened). ``act_out``: the active states of the last map. ``info`` = (iteration,
    residual, mode, history length).
    """
    nn = x.shape[0]
    n_hist = int(info[3])
    res = np.inf
    verdict = STEP
    first = int(info[0])
    # A bool value, not the literal True, and a contiguous Jacobian: the arguments Python
    # passes, so that run and newton_advance load their compiled code, not compile a
    # second specialization (seconds of a cold compile each).
    yes = nn >= 0
    for it in range(first, max_iter + 1):
        info[0] = it
        status = run(pm, rs, yes, t0, x, mode, t0 + span, yes, max_events, max_iterations,
                     zeno_events, zeno_window, step_budget, rec, counts)
        if status != COMPLETED:
            verdict = HANDOVER
            break
        ns, nt = counts[0], counts[1]
        act = active_states(moving, cyclic, rec[1][:ns], rec[6][:nt], rec[7][:nt], nn)
        end_mode = rs[4][MODE]
        for i in range(nn):
            act_out[i] = act[i]
        verdict, res, n_hist = newton_advance(np.ascontiguousarray(rs[1][:nn, :nn]), yes, x,
                                              mode, rs[0][:nn], end_mode, act, cyclic, tol,
                                              history, n_hist, nxt)
        if verdict == RESTART:
            mode = end_mode
        elif verdict != STEP:
            break
        for i in range(nn):
            x[i] = nxt[i]
    info[1] = res
    info[2] = mode
    info[3] = n_hist
    return verdict


class KernelMap:
    """The exact period map of one parameter set."""

    def __init__(self, model: NumericModel, t0: float, T: float,
                 options: SimOptions | None = None):
        self.model = model
        self.t0 = t0
        self.T = T
        self._runner = Runner(model, options)
        self.options = self._runner.options
        self._moving: np.ndarray | None = moving_states(model)
        self.cyclic = model.structure.cyclic
        # Work arrays of the compiled Newton (exact_newton), reused point after point.
        self.rec = buffers(NEWTON_CAPACITY, model.structure.N)
        self.info = np.zeros(4)

    @property
    def runner(self) -> Runner:
        """The runner of the set mapped now (re-pointed when first needed after
        :meth:`use`: a map re-pointed only for its period runs nothing)."""
        r = self._runner
        if r.model is not self.model:
            r.use(self.model)
        return r

    @property
    def moving(self) -> np.ndarray:
        """Per mode, the states its flow changes (:func:`moving_states`)."""
        if self._moving is None:
            self._moving = moving_states(self.model)
        return self._moving

    def bound(self, deadline: tuple[float, str] | None) -> None:
        self._runner.deadline = deadline

    def use(self, model: NumericModel, t0: float, T: float) -> None:
        """Map another parameter set of the same model from now on.

        Raises
        ------
        ValueError
            If ``model`` is a numeric model of another model (structure).
        """
        if model.structure is not self.model.structure:
            raise ValueError("a period map serves the parameter sets of one model")
        if model is not self.model:
            self.model = model
            self._moving = None
        self.t0, self.T = t0, T

    def __call__(self, x: np.ndarray, mode: int, n: int, sensitivity: bool = True
                 ) -> PeriodImage:
        rec = self.runner.run(self.t0, self.t0 + n * self.T, x, mode, sensitivity=sensitivity)
        return self._image(rec)

    def _image(self, rec: RunRecord, act: np.ndarray | None = None) -> PeriodImage:
        nn = self.cyclic.shape[0]
        if act is None:
            act = active_states(self.moving, self.cyclic, rec.seg_mode, rec.tr_zb, rec.tr_za,
                                nn)
        J = None if rec.jacobian is None else rec.jacobian[:nn, :nn]
        # (the end state: a view of the record's own copy of it)
        return PeriodImage(rec.final_z[:nn], rec.final_mode, J, act, rec,
                           "" if rec.status == "completed" else rec.message)

    def iterate(self, x: np.ndarray, mode: int, n: int, tol: float, max_iter: int,
                nxt: np.ndarray, history: np.ndarray
                ) -> tuple[int, int, float, int, int, PeriodImage | None]:
        """Newton's iterations from ``(x, mode)`` compiled (:func:`exact_newton`, the same
        rule as :func:`newton`'s loop); ``x`` is updated in place.

        Returns ``(verdict, iteration, residual, mode, history length, image)``, the
        image of the converged map (else None). At :data:`HANDOVER` Newton goes on from
        iteration ``iteration`` at ``(x, mode)`` through the Python loop."""
        r = self.runner
        opts = r.options
        info = self.info
        info[0], info[1], info[2], info[3] = 1.0, np.inf, mode, 0.0
        act = np.zeros(len(x), dtype=np.bool_)
        verdict = exact_newton(r.pm, r.state, self.moving, self.cyclic, float(self.t0),
                               n * float(self.T), x, int(mode), float(tol), int(max_iter),
                               opts.max_events, opts.max_iterations, opts.zeno_events,
                               float(r.zeno_window), STEP_BUDGET, self.rec, r.counts, nxt,
                               history, act, info)
        it, res, mode, n_hist = info.tolist()
        image = None
        if verdict == CONVERGED:
            image = self._image(r.adopt(self.t0, self.rec, True), act)
        return verdict, int(it), res, int(mode), int(n_hist), image


class SmoothMap:
    """The period map of a non-linear (smoothed) mode by ``solve_ivp``.

    It is integrated tighter than a plain run (``rtol <= 1e-10``): Newton with a
    finite-difference Jacobian needs a map smooth to well below the tolerance,
    and the residual cannot go below the integration's accuracy (the caller's
    tolerance is raised to ``1e3 rtol``, :attr:`tol_floor`).
    """

    def __init__(self, model: NumericModel, t0: float, T: float):
        self.model = model
        self.t0 = t0
        self.T = T
        base = solver_options(model)
        self.rtol = min(float(base.get("rtol", 1e-8)), 1e-10)
        self.opts = {"rtol": self.rtol, "atol": min(float(base.get("atol", 1e-10)), 1e-12)}
        self.tol_floor = 1e3 * self.rtol
        self.act = moving_states(model)[model.structure.initial_mode] & ~model.structure.cyclic
        self.deadline: tuple[float, str] | None = None

    def bound(self, deadline: tuple[float, str] | None) -> None:
        self.deadline = deadline

    def end(self, x: np.ndarray, mode: int, n: int) -> tuple[np.ndarray, str]:
        left = None if self.deadline is None else self.deadline[0] - time.monotonic()
        if left is not None and left <= 0:
            return np.asarray(x, dtype=float), self.deadline[1]
        try:
            sol = integrate(self.model, mode, self.t0, self.t0 + n * self.T, x,
                            max_wall=left, **self.opts)
        except TimeoutError:
            return np.asarray(x, dtype=float), self.deadline[1]
        if not sol.success:
            return np.asarray(x, dtype=float), f"solve_ivp: {sol.message}"
        return sol.y[:, -1].copy(), ""

    def __call__(self, x: np.ndarray, mode: int, n: int, sensitivity: bool = True
                 ) -> PeriodImage:
        x = np.asarray(x, dtype=float)
        px, msg = self.end(x, mode, n)
        if msg or not sensitivity:
            return PeriodImage(px, mode, None, self.act.copy(), None, msg)
        nn = self.model.n
        J = np.eye(nn)
        for j in np.flatnonzero(self.act):
            e = 1e-6 * max(1.0, abs(x[j]))
            xp = x.copy()
            xp[j] += e
            pj, msg = self.end(xp, mode, n)
            if msg:
                return PeriodImage(px, mode, None, self.act.copy(), None, msg)
            J[:, j] = (pj - px) / e
        return PeriodImage(px, mode, J, self.act.copy(), None, "")


def residual(x: np.ndarray, image: PeriodImage) -> float:
    """``|P(x) - x| / (1 + |x|)`` on the active states."""
    return float(periodicity_residual(np.asarray(x, dtype=float), image.x, image.active))


def _jacobian(image: PeriodImage) -> np.ndarray:
    return image.jacobian if image.jacobian is not None else np.eye(len(image.x))


@dataclass
class NewtonResult:
    converged: bool
    x: np.ndarray
    mode: int
    image: PeriodImage | None
    iterations: int
    residual: float


def newton(pmap: PeriodMap, x: np.ndarray, mode: int, n: int, tol: float, max_iter: int,
           cyclic: np.ndarray) -> NewtonResult:
    """Newton on ``P^n(x) - x = 0`` over the active states, from ``(x, mode)``.

    A map that ends in another mode restarts from its end point (the orbit's
    phase ``t0`` lies in that mode); the iteration stops as not converging when
    the residual has not halved in three iterations (:func:`newton_advance`, the one
    rule). On the exact map the iterations run compiled (:meth:`KernelMap.iterate`)
    and come back here only for a map the kernel does not complete in one call.
    """
    x = np.array(x, dtype=float)
    nxt = np.empty_like(x)
    history = np.empty(max_iter + 1)
    n_hist = 0
    first = 1
    image = None
    res = float("inf")
    if isinstance(pmap, KernelMap):
        verdict, it, res, mode, n_hist, image = pmap.iterate(x, mode, n, tol, max_iter, nxt,
                                                             history)
        if verdict != HANDOVER:
            return NewtonResult(verdict == CONVERGED, x, mode, image, it, res)
        first = it
    for it in range(first, max_iter + 1):
        image = pmap(x, mode, n)
        if not image.ok:
            return NewtonResult(False, x, mode, image, it, float("inf"))
        verdict, res, n_hist = newton_advance(
            _jacobian(image), image.jacobian is not None, x, mode, image.x, image.mode,
            image.active, cyclic, tol, history, n_hist, nxt)
        if verdict == CONVERGED:
            return NewtonResult(True, x, mode, image, it, res)
        if verdict != STEP and verdict != RESTART:
            return NewtonResult(False, x, mode, image, it, res)
        mode = image.mode
        x, nxt = nxt, x
    return NewtonResult(False, x, mode, image, max_iter, res)


def floquet(jacobian: np.ndarray | None, active: np.ndarray
            ) -> tuple[np.ndarray, bool | None]:
    """Floquet multipliers (eigenvalues of the active block, largest modulus first) and
    stability (:func:`stable_multipliers`; None without a Jacobian)."""
    if jacobian is None:
        return np.zeros(0, dtype=complex), None
    mults = floquet_multipliers(np.ascontiguousarray(jacobian), active)
    return mults, bool(stable_multipliers(mults))


@njit(cache=True)
def stable_multipliers(mults):
    """The one stability rule: every multiplier inside the unit circle (sorted by modulus:
    the first decides; NaN, from a Jacobian that is not finite, fails)."""
    return mults.shape[0] == 0 or abs(mults[0]) < 1.0


@njit(cache=True)
def not_isolated(mults, far, reach):
    """Whether a converged fixed point is no isolated orbit: ``(at_one, beyond)``, a
    multiplier at +1 (within :data:`~pwsys.core.options.UNIT_MULTIPLIER`), and a start
    ``|x| = far`` more than :data:`~pwsys.core.options.FAR_BEYOND` times beyond the
    ``reach`` of the motion (a resonance's "fixed point")."""
    at_one = False
    for q in range(mults.shape[0]):
        if abs(mults[q] - 1.0) <= UNIT_MULTIPLIER:
            at_one = True
    return at_one, far > FAR_BEYOND * (1.0 + reach)


@njit(cache=True)
def floquet_multipliers(J, act):
    """Eigenvalues of the active block of ``J``, largest modulus first (compiled: LAPACK
    without numpy's per-call overhead, once per sweep point)."""
    idx = np.flatnonzero(act)
    k = idx.shape[0]
    A = np.empty((k, k), dtype=np.complex128)
    finite = True
    for a in range(k):
        for b in range(k):
            A[a, b] = J[idx[a], idx[b]]
            if not np.isfinite(J[idx[a], idx[b]]):
                finite = False
    if not finite:
        return np.full(k, np.nan + 0j)
    if k == 0:
        return np.zeros(0, dtype=np.complex128)
    w = np.linalg.eigvals(A)
    # Largest modulus first, ties in LAPACK's order (an insertion sort: k is small, and
    # numba's mergesort costs seconds of a cold compile).
    for a in range(1, k):
        v = w[a]
        b = a
        while b > 0 and abs(w[b - 1]) < abs(v):
            w[b] = w[b - 1]
            b -= 1
        w[b] = v
    return w
