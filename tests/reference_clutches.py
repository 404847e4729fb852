"""An independent reference for Modelica's Rotational.Examples.CoupledClutches.

Nothing here imports pwsys; the model is written again from its physics:

* four inertias ``J1..J4`` in a chain ``J1 -clutch1- J2 -clutch2- J3 -clutch3- J4``,
  state the four absolute speeds ``w1..w4``, ``w1(0) = 10``, the others at rest;
* a drive torque ``10 sin(2 pi 5 t)`` on ``J1``;
* clutch ``k`` between inertias ``k`` and ``k+1`` with slip ``s_k = w_k - w_{k+1}``,
  normal force ``fn_k = fn_max f_k(t)`` (``f_1 = sin(2 pi 0.2 t + pi/2)``, ``f_2``
  and ``f_3`` steps 0 -> 1 at 0.4 s and 0.9 s), kinetic torque ``mu cgeo fn_k``,
  static limit ``peak mu cgeo fn_k``.

Per clutch a mode: ``free`` (``fn <= 0``: no torque), ``forward`` / ``backward``
(slipping with ``s > 0`` / ``s < 0``: the kinetic torque against the slip),
``stuck`` (``s = 0`` held by a constraint torque). ``tau_k`` is the torque clutch k
passes from its first inertia to its second (``-tau_k`` on ``J_k``, ``+tau_k`` on
``J_{k+1}``). The stuck clutches split the chain into rigid groups; a group's
acceleration is its net external torque over its inertia, and the constraint
torque of a stuck clutch follows from the part of its group on its left. Every
derivative and every stuck torque is then a function of ``t`` alone in a mode (the
friction torques do not depend on the speeds), so the stuck-limit and normal-force
guards are located by ``brentq`` on exact functions; the slip guards on
solve_ivp's dense output (DOP853).

At every event the modes are chosen again: an engaged clutch with ``s != 0`` slips
in the direction of ``s``; the engaged clutches at ``s = 0`` (those stuck and the one
whose slip just reached zero) are given every one of the ``3^k`` combinations of
stuck / forward / backward, and the consistent combination is kept: every stuck
torque within its limit, every slipping clutch accelerating in its direction. A
condition that sits at its bound at the event (``|tau| = limit`` where a stuck
torque reaches it) is judged by its time derivative there (complex step): the
mode must hold just after the event. No or several consistent combinations
raise :class:`AmbiguousEvent`, unless ``prefer_stuck``: then, of several, the one whose
stuck set contains every other's is kept (Modelica's rule: a clutch at rest breaks loose
only past its static limit; with ``peak > 1`` a slip can end where both sticking and
slipping on are consistent, the stuck torque between the kinetic and the static one).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

CLUTCHES = ("clutch1", "clutch2", "clutch3")
FREE, STUCK, FORWARD, BACKWARD = "free", "stuck", "forward", "backward"
SIGN = {FORWARD: 1.0, BACKWARD: -1.0}
H = 1e-30          # complex step
TOL_VALUE = 1e-9   # a condition within this of its bound is judged by its slope (N m, rad/s^2)
TOL_SLOPE = 1e-9   # ... and a slope within this of zero is undecided (ambiguous)
TOL_SLIP = 1e-10   # an engaged clutch with |s| below this at an event counts as s = 0


class AmbiguousEvent(RuntimeError):
    """No, or more than one, consistent combination of clutch modes at an event."""


@dataclass(frozen=True)
class Params:
    J: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    w0: float = 10.0
    T1: float = 10.0
    f1: float = 5.0
    fn_max: float = 20.0
    mu: float = 0.5
    peak: float = 1.1
    cgeo: float = 1.0
    f2: float = 0.2
    steps: tuple[float, float] = (0.4, 0.9)   # clutch2's and clutch3's normal force 0 -> 1


@dataclass(frozen=True)
class ModeChange:
    t: float
    clutch: str
    source: str
    target: str
    cause: str   # what fired: "slip clutch2", "limit clutch1", "step clutch3", ...


@dataclass
class Piece:
    t0: float
    t1: float
    modes: tuple[str, str, str]
    sched: tuple[float, float]
    sol: object   # dense output


@dataclass
class ClutchRun:
    params: Params
    changes: list[ModeChange] = field(default_factory=list)
    pieces: list[Piece] = field(default_factory=list)
    # at each event: (t, cause, the consistent combinations' count, the combinations tried)
    decisions: list[tuple[float, str, int, int]] = field(default_factory=list)
    # events with several consistent combinations resolved by ``prefer_stuck``
    ties: list[tuple[float, str, list, tuple]] = field(default_factory=list)

    def speeds(self, t: Sequence[float] | np.ndarray) -> np.ndarray:
        """The four speeds at the times ``t``, shape ``(len(t), 4)``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((t.size, 4))
        edges = np.array([p.t1 for p in self.pieces])
        idx = np.minimum(np.searchsorted(edges, t, side="left"), len(self.pieces) - 1)
        for i, p in enumerate(self.pieces):
            sel = idx == i
            if sel.any():
                if p.t1 <= p.t0:
                    out[sel] = p.sol(p.t0)[None, :]
                else:
                    out[sel] = np.asarray(p.sol(t[sel])).T
        return out

    def modes_at(self, t: float) -> tuple[str, str, str]:
        for p in self.pieces:
            if p.t0 <= t < p.t1:
                return p.modes
        return self.pieces[-1].modes


class CoupledClutches:
    def __init__(self, params: Params | None = None, prefer_stuck: bool = False) -> None:
        self.p = params or Params()
        self.prefer_stuck = prefer_stuck

    # -------------------------------------------------------------- inputs
    def drive(self, t):
        p = self.p
        return p.T1 * np.sin(2 * np.pi * p.f1 * t)

    def fn(self, k: int, t, sched: tuple[float, float]):
        """Normal force of clutch k (0-based); the steps' values are the piece's."""
        p = self.p
        if k == 0:
            return p.fn_max * np.sin(2 * np.pi * p.f2 * t + np.pi / 2)
        return p.fn_max * sched[k - 1] + 0.0 * t

    def sched_at(self, t: float) -> tuple[float, float]:
        """The steps' values just after ``t`` (a step at ``t`` has happened)."""
        return tuple(1.0 if t >= ts else 0.0 for ts in self.p.steps)  # type: ignore[return-value]

    # -------------------------------------------------------------- dynamics
    def dynamics(self, t, modes: Sequence[str], sched: tuple[float, float]):
        """Accelerations of the four inertias and the three clutch torques ``tau_k``
        (stuck: the constraint torque) at ``t`` (real or complex) in ``modes``."""
        p = self.p
        f = [self.drive(t), 0.0 * t, 0.0 * t, 0.0 * t]
        tau = [0.0 * t] * 3
        for k, m in enumerate(modes):
            if m in SIGN:
                T = SIGN[m] * p.mu * p.cgeo * self.fn(k, t, sched)
                tau[k] = T
                f[k] = f[k] - T
                f[k + 1] = f[k + 1] + T
        acc = [0.0 * t] * 4
        start = 0
        for end in range(4):   # groups [start..end] of inertias joined by stuck clutches
            if end < 3 and modes[end] == STUCK:
                continue
            members = range(start, end + 1)
            a = sum(f[i] for i in members) / sum(p.J[i] for i in members)
            for i in members:
                acc[i] = a
            left_f, left_J = 0.0 * t, 0.0
            for k in range(start, end):   # stuck clutches inside the group
                left_f = left_f + f[k]
                left_J += p.J[k]
                tau[k] = left_f - left_J * a
            start = end + 1
        return acc, tau

    def limit(self, k: int, t, sched):
        p = self.p
        return p.peak * p.mu * p.cgeo * self.fn(k, t, sched)

    # -------------------------------------------------------------- mode choice
    def margins(self, t, modes, sched, which: Sequence[int]):
        """The consistency margins (positive: holds) of the clutches ``which``."""
        acc, tau = self.dynamics(t, modes, sched)
        out = []
        for k in which:
            m = modes[k]
            if m == STUCK:
                sgn = 1.0 if np.real(tau[k]) >= 0 else -1.0
                out.append(self.limit(k, t, sched) - sgn * tau[k])
            else:
                out.append(SIGN[m] * (acc[k] - acc[k + 1]))
        return out

    def consistent(self, t: float, modes, sched, which) -> tuple[bool, bool]:
        """(holds just after t, undecided)."""
        vals = self.margins(t + 1j * H, modes, sched, which)
        ok, undecided = True, False
        for v in vals:
            v = complex(v)
            val, slope = v.real, v.imag / H
            if val > TOL_VALUE:
                continue
            if val < -TOL_VALUE:
                ok = False
                continue
            if slope > TOL_SLOPE:
                continue
            if slope < -TOL_SLOPE:
                ok = False
                continue
            undecided = True
        return ok, undecided

    def engaged(self, k: int, t: float, sched) -> bool:
        """fn > 0 just after t (judged by the slope when fn is at zero)."""
        v = complex(self.fn(k, t + 1j * H, sched))
        if abs(v.real) > 1e-12 * self.p.fn_max:
            return v.real > 0
        return v.imag / H > 0

    def choose(self, t: float, w: np.ndarray, sched, previous, zero: set[int], cause: str,
               run: ClutchRun | None):
        """The modes after an event at ``t``: enumerate the engaged clutches at s = 0."""
        modes = [FREE] * 3
        Z = []
        for k in range(3):
            if not self.engaged(k, t, sched):
                continue
            s = w[k] - w[k + 1]
            if (previous is not None and previous[k] == STUCK) or k in zero \
                    or abs(s) < TOL_SLIP:
                Z.append(k)
            else:
                modes[k] = FORWARD if s > 0 else BACKWARD
        found = []
        undecided = []
        for combo in itertools.product((STUCK, FORWARD, BACKWARD), repeat=len(Z)):
            cand = list(modes)
            for k, m in zip(Z, combo, strict=True):
                cand[k] = m
            ok, und = self.consistent(t, cand, sched, Z)
            if und:
                undecided.append(tuple(cand))
            elif ok:
                found.append(tuple(cand))
        if run is not None:
            run.decisions.append((t, cause, len(found), 3 ** len(Z)))
        if not undecided and len(found) > 1 and self.prefer_stuck:
            stuck = [{k for k in Z if c[k] == STUCK} for c in found]
            top = [c for c, st in zip(found, stuck, strict=True)
                   if all(other <= st for other in stuck)]
            if len(top) == 1:
                if run is not None:
                    run.ties.append((t, cause, found, top[0]))
                found = top
        if undecided or len(found) != 1:
            raise AmbiguousEvent(f"t={t!r} ({cause}): consistent {found}, undecided "
                                 f"{undecided}, speeds {w.tolist()}")
        return found[0]

    # -------------------------------------------------------------- flow
    def rhs(self, modes, sched):
        def f(t, w):
            acc, _ = self.dynamics(t, modes, sched)
            return np.array(acc, dtype=float)
        return f

    def guards(self, modes, sched):
        """(event function, direction, kind, clutch, exact t-only function or None)."""
        out = []
        for k, m in enumerate(modes):
            if m in SIGN:
                out.append((lambda t, w, k=k: w[k] - w[k + 1], -SIGN[m], "slip", k, None))
            elif m == STUCK:
                for sgn in (1.0, -1.0):
                    def g(t, k=k, sgn=sgn):
                        _, tau = self.dynamics(t, modes, sched)
                        return self.limit(k, t, sched) - sgn * tau[k]
                    out.append((lambda t, w, g=g: g(t), -1, "limit", k, g))
            if k == 0:   # clutch1's normal force crosses zero (the steps are time events)
                def g0(t, sched=sched):
                    return self.fn(0, t, sched)
                out.append((lambda t, w, g0=g0: g0(t), -1 if m != FREE else 1,
                            "release" if m != FREE else "engage", 0, g0))
        return out

    def run(self, t_end: float = 1.5, rtol: float = 1e-12, atol: float = 1e-12,
            method: str = "DOP853", max_step: float = 2e-3) -> ClutchRun:
        out = ClutchRun(self.p)
        t = 0.0
        w = np.array([self.p.w0, 0.0, 0.0, 0.0])
        sched = self.sched_at(t)
        modes = self.choose(t, w, sched, None, set(), "start", out)
        while t < t_end:
            later = [ts for ts in self.p.steps if ts > t]
            t_stop = min([t_end, *later])
            gs = self.guards(modes, sched)
            events = []
            for fn, direction, *_ in gs:
                def ev(tt, ww, fn=fn):
                    return fn(tt, ww)
                ev.terminal = True
                ev.direction = direction
                events.append(ev)
            sol = solve_ivp(self.rhs(modes, sched), (t, t_stop), w, method=method,
                            rtol=rtol, atol=atol, max_step=max_step, dense_output=True,
                            events=events or None)
            if sol.status < 0:
                raise RuntimeError(sol.message)
            fired = [(float(sol.t_events[i][0]), i) for i in range(len(gs))
                     if sol.t_events[i].size]
            if fired:
                te, i = min(fired)
                fn, direction, kind, k, exact = gs[i]
                te = self._refine(fn, exact, sol.sol, te, t)
                piece = Piece(t, te, tuple(modes), sched, sol.sol)
                out.pieces.append(piece)
                w = np.asarray(sol.sol(te), dtype=float).copy()
                # any other guard at zero there too?
                also = [gs[j][2] + " " + CLUTCHES[gs[j][3]] for j in range(len(gs))
                        if j != i and abs(gs[j][0](te, w)) < 1e-9]
                if also:
                    raise AmbiguousEvent(f"t={te}: {kind} {CLUTCHES[k]} together with {also}")
                t = te
                cause = f"{kind} {CLUTCHES[k]}"
                zero = {k} if kind == "slip" else set()
            else:
                out.pieces.append(Piece(t, t_stop, tuple(modes), sched, sol.sol))
                t = t_stop
                w = np.asarray(sol.y[:, -1], dtype=float).copy()
                if t >= t_end:
                    break
                new_sched = self.sched_at(t)
                cause = "step " + ", ".join(CLUTCHES[j + 1] for j in range(2)
                                            if new_sched[j] != sched[j])
                sched = new_sched
                zero = set()
            new = self.choose(t, w, sched, modes, zero, cause, out)
            for k in range(3):
                if new[k] != modes[k]:
                    out.changes.append(ModeChange(t, CLUTCHES[k], modes[k], new[k], cause))
            w = self._join(w, new)
            modes = new
        return out

    def _join(self, w: np.ndarray, modes) -> np.ndarray:
        """Stuck groups get one speed (their momentum kept): the slip that just reached
        zero is put at zero exactly, so the group's speeds stay bit-identical."""
        w = w.copy()
        J = np.asarray(self.p.J)
        start = 0
        for end in range(4):
            if end < 3 and modes[end] == STUCK:
                continue
            if end > start:
                sl = slice(start, end + 1)
                w[sl] = float(J[sl] @ w[sl] / J[sl].sum())
            start = end + 1
        return w

    @staticmethod
    def _refine(fn, exact, dense, te: float, t0: float) -> float:
        """The guard's zero near solve_ivp's ``te``: brentq on the exact t-only function
        (stuck limits, normal force) or on the dense output (slips), to ~1e-15 s."""
        g = (lambda s: exact(s)) if exact is not None else (lambda s: fn(s, dense(s)))
        if g(te) == 0.0:
            return te
        step = 1e-12
        while step < 1e-3:
            a, b = max(t0, te - step), te + step
            ga, gb = g(a), g(b)
            if ga * gb < 0:
                return float(brentq(g, a, b, xtol=1e-16, rtol=4 * np.finfo(float).eps,
                                    maxiter=200))
            step *= 4
        return te


def coupled_clutches_reference(t_end: float = 1.5, rtol: float = 1e-12, atol: float = 1e-12,
                               params: Params | None = None, method: str = "DOP853",
                               prefer_stuck: bool = False) -> ClutchRun:
    """The reference run: ``.changes`` (time, clutch, old mode, new mode, cause) and
    ``.speeds(t)`` (the four speeds at the times ``t``)."""
    return CoupledClutches(params, prefer_stuck).run(t_end, rtol=rtol, atol=atol,
                                                     method=method)


if __name__ == "__main__":
    r = coupled_clutches_reference()
    for c in r.changes:
        print(f"{c.t:.15f}  {c.clutch}  {c.source:>8} -> {c.target:<8}  ({c.cause})")
    for d in r.decisions:
        print("decision", d)
    print(r.speeds([0.0, 0.5, 1.0, 1.5]))
