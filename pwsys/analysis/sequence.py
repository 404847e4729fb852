"""Newton on an orbit whose sequence of transitions is known (a sweep's next point).

Between two nearby points of a sweep the orbit usually keeps its structure:
the same modes, entered through the same transitions, in the same order.
With that sequence fixed, the periodic orbit is the root of a small square
system whose unknowns are the start state and the event times,

* ``g_j(z_j^-) = 0``: the guard of the ``j``-th transition is at zero at its
  time ``t_j``, where ``z_j^- = expm(M_j (t_j - t_{j-1})) w_{j-1}`` and
  ``w_j = R_j z_j^-`` (the reset);
* ``x(t0 + T) = x(t0)`` on the active states,

and it needs no event search at all: each evaluation is one matrix
exponential per segment. Its Jacobian is exact (``d z_j^- / d t_j = M_j
z_j^-``), so Newton converges quadratically, at a small fraction of the cost
of one period map. The root is only a *start*: the period map that follows,
with its full event search, confirms that it is periodic (then one map is all
the point needs) or, if the structure did change, Newton on the period map
goes on from there. Where orbits coexist the root picks one of them, perhaps
an unstable one; ``steady_state`` does not keep an unstable orbit reached
this way (it searches again without such starts).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg.lapack import dgesv as _gesv

from ..core.flow import mode_flow
from ..core.model import HybridModel, TransitionRule
from ..core.trajectory import Transition

MAX_ITER = 12
# Newton step (relative to the state, and to the span for times) after which the root
# is taken as found: convergence is quadratic, so the error left is of the order of its
# square (the period map that follows judges the start anyway).
STEP_TOL = 1e-8


def rules_of(model: HybridModel, mode0: int, transitions: Sequence[Transition]
             ) -> tuple[TransitionRule, ...] | None:
    """The model's rules behind ``transitions`` (from ``mode0``), or None.

    None when the sequence cannot be solved with fixed event times: a
    transition taken at the instant of another (immediate ones), a rule the
    model does not have, or an orbit that does not come back to ``mode0``.
    """
    rules: list[TransitionRule] = []
    mode = mode0
    for tr in transitions:
        if tr.immediate or model.modes[mode].name != tr.source:
            return None
        rule = next((r for r in model.modes[mode].transitions
                     if r.name == tr.name and model.modes[r.target].name == tr.target), None)
        if rule is None:
            return None
        rules.append(rule)
        mode = rule.target
    if mode != mode0:
        return None
    return tuple(rules)


def solve_sequence(model: HybridModel, x: np.ndarray, mode0: int,
                   rules: Sequence[TransitionRule], times: np.ndarray, t0: float,
                   span: float, h_max: float, cyclic: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray] | None:
    """Start state and event times of the orbit with the transition sequence ``rules``.

    Parameters
    ----------
    model : HybridModel
        The numeric model.
    x : ndarray
        Guess of the state at ``t0`` (physical states).
    mode0 : int
        The mode at ``t0`` (the sequence leaves it and comes back to it).
    rules : sequence of TransitionRule
        The transitions of one period, in order (see :func:`rules_of`).
    times : ndarray
        Guesses of their times, increasing within ``(t0, t0 + span)``.
    t0, span : float
        Phase and length of the orbit.
    h_max : float
        Search-step bound the period map uses: the modes' cached flows are shared.
    cyclic : ndarray of bool
        States left out of the periodicity condition.

    Returns
    -------
    (x, times) or None
        The root, or None if Newton did not converge (a structure that no
        longer exists, event times out of order, a singular system).
    """
    n, N = model.n, model.N
    k = len(rules)
    modes = [mode0] + [r.target for r in rules]
    moving = np.zeros(n, dtype=bool)
    for m in set(modes):
        moving |= np.any(model.modes[m].M[:n] != 0, axis=1)
    for r in rules:
        if r.reset is not None:
            moving |= np.any(r.reset[:n] != np.eye(N)[:n], axis=1)
    act = np.flatnonzero(moving & ~cyclic)
    na = act.size
    if na == 0:
        return None
    flows = [mode_flow(model.modes[m], h_max) for m in modes]
    Ms = [model.modes[m].M for m in modes]
    guards = [model.modes[r.source].guards[r.guard].row for r in rules]
    resets = [r.reset for r in rules]
    u0 = model.generator.state(t0)
    x = np.asarray(x, dtype=float).copy()
    t = np.asarray(times, dtype=float).copy()
    t_end = t0 + span
    p = na + k
    eye = np.zeros((N, p))
    eye[act, np.arange(na)] = 1.0
    last_step = np.inf
    for _ in range(MAX_ITER):
        # Tiny arrays: the bookkeeping in Python floats, the algebra in numpy.
        edges = [t0, *t.tolist(), t_end]
        taus = [b - a for a, b in zip(edges[:-1], edges[1:], strict=True)]
        if min(taus) <= 0.0:
            return None
        F = np.empty(p)
        J = np.empty((p, p))
        w = np.concatenate((x, u0))
        D = eye.copy()
        for j in range(k + 1):
            Phi = flows[j].expm(taus[j])
            zm = Phi @ w
            Dm = Phi @ D
            Mz = Ms[j] @ zm
            if j > 0:
                Dm[:, na + j - 1] -= Mz  # the segment starts at t_{j-1} ...
            if j < k:
                Dm[:, na + j] += Mz  # ... and ends at t_j
                F[j] = guards[j] @ zm
                J[j] = guards[j] @ Dm
                R = resets[j]
                w, D = (zm, Dm) if R is None else (R @ zm, R @ Dm)
            else:
                F[k:] = zm[act] - x[act]
                J[k:] = Dm[act] - eye[act]
        _, _, step, info = _gesv(J, -F)
        if info != 0:
            return None  # singular: no isolated root of this structure here
        if k == 0:
            # One mode: the period map is affine and the step lands on its fixed point.
            x[act] += step[:na]
            return (x, t) if np.isfinite(step).all() else None
        # Damped where a full step would shrink a segment by more than half (events
        # out of order): Newton from a poor start overshoots the event times first.
        dtau = np.diff(np.concatenate(([0.0], step[na:], [0.0])))
        shrink = -dtau / np.array(taus)
        worst = float(shrink.max())
        damped = worst > 0.5
        if damped:
            step *= 0.5 / worst
        x[act] += step[:na]
        t += step[na:]
        mag = np.abs(step)
        size = max(float(mag[:na].max()) / (1.0 + float(np.abs(x[act]).max())),
                   float(mag[na:].max()) / span)
        if not size < np.inf:  # also NaN
            return None
        if size <= STEP_TOL and not damped:  # a damped step says nothing about the root
            if not (t0 < t[0] and np.all(np.diff(t) > 0) and t[-1] < t_end):
                return None
            return x, t
        if size > 4 * last_step:
            return None  # diverging: the structure is not the one of the guess
        last_step = size
    return None
