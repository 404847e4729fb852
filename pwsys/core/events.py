"""Guard crossings on the exact flow of one mode.

Search: the flow is advanced in blocks of exact steps (``ModeFlow``); at the
step ends the guards ``g`` and their derivatives ``g'``, ``g''`` are known
exactly. A step can hide a crossing only if ``g``, ``g'`` or ``g''`` changes
sign on it; the step length (half a radian of the fastest eigenvalue) makes a
second sign change of ``g''`` within one step impossible in practice. Flagged
steps are pruned with a slope bound and otherwise split at the zeros of
``g''`` and ``g'`` into pieces on which ``g`` is monotone, so a dip below zero
and back inside one step (a double crossing) is found too.

Refinement: ``scipy.optimize.brentq`` on ``g(tau) = row @ expm(M tau) z``,
i.e. on the exact solution, to an absolute time tolerance of ~1e-14 s.

Entry: a guard that is (numerically) zero when its mode is entered takes the
sign of its first non-zero time derivative; it fires at once only if that
sign points out through the guard's direction.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.optimize import brentq

from ..errors import SimulationError
from .flow import BLOCK, ModeFlow

EPS = np.finfo(float).eps
XTOL = 1e-14


@dataclass(frozen=True)
class Crossing:
    """A guard crossing found in a search."""

    guard: int
    t: float
    direction: int  # +1: negative -> positive, -1: positive -> negative
    z: np.ndarray  # augmented state at t


def entry_signs(flow: ModeFlow, z: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Effective sign of every guard just after entering at ``z`` and which were at zero.

    Returns
    -------
    signs : ndarray of float
        +1, -1, or 0 (identically zero along the flow).
    at_zero : ndarray of bool
        Guards that were zero (to rounding) at entry.
    """
    n_g = flow.n_guards
    if n_g == 0:
        return np.zeros(0), np.zeros(0, dtype=bool)
    order = flow.M.shape[0]
    # The usual entry, no guard at zero (each takes its own sign), from g and g' (the
    # ladder's first rows) in scalar arithmetic: the rule below for that case.
    g01 = flow.ladder[: 2 * n_g] @ z
    d0, d1 = g01[:n_g].tolist(), g01[n_g:].tolist()
    s0 = (flow.info.abs_guards @ np.abs(z)).tolist()
    late = max(1.0, abs(t))
    if all(abs(g) > 64 * EPS * s + abs(g1) * 1e-13 * late
           for g, g1, s in zip(d0, d1, s0, strict=True)):
        return np.sign(g01[:n_g]), np.zeros(n_g, dtype=bool)
    # Row k: the k-th time derivative of every guard, with its rounding scale
    # |G| |M|^k |z|; all orders at once (flow.entry_rows stacks G M^k).
    d = (flow.entry_rows @ z).reshape(order + 1, n_g)
    scale = (flow.entry_scales @ np.abs(z)).reshape(order + 1, n_g)
    tol = 64 * EPS * scale
    tol[0] += np.abs(d[1]) * 1e-13 * late
    big = np.abs(d) > tol
    at_zero = ~big[0]
    first = np.argmax(big, axis=0)  # the first derivative clear of rounding (0: g itself)
    signs = np.where(big.any(axis=0), np.sign(d[first, np.arange(n_g)]), 0.0)
    return signs, at_zero


class Deadline(Exception):
    """The wall-clock bound of a run passed during a search; ``t`` is how far it got."""

    def __init__(self, t: float):
        super().__init__(t)
        self.t = t


def search(flow: ModeFlow, t_a: float, z_a: np.ndarray, t_end: float,
           signs: np.ndarray, directions: list[set[int]],
           offsets: np.ndarray | None = None,
           deadline: float | None = None) -> list[Crossing] | None:
    """Earliest guard crossing after ``t_a`` (up to ``t_end``) from ``z_a``.

    Parameters
    ----------
    signs : ndarray
        Effective sign of each guard at ``t_a`` (from :func:`entry_signs`).
    directions : list of set of int
        For each guard, the crossing directions that some transition listens
        to (+1 rising, -1 falling); crossings in other directions pass.
    deadline : float, optional
        ``time.monotonic()`` value after which :class:`Deadline` is raised.
    offsets : ndarray, optional
        Entry values of guards that were at zero (to rounding) on entry: for
        this segment such a guard is taken as exactly zero at ``t_a``, so a
        residual of the wrong sign cannot fake or hide a crossing.

    Returns
    -------
    list of Crossing or None
        All crossings at the earliest event instant (simultaneous within the
        time tolerance), or None if no guard fires before ``t_end``.
    """
    if flow.n_guards == 0:
        return None
    h = flow.h
    n_g = flow.n_guards
    t_b, z_b = t_a, z_a
    done = 0  # steps taken: times are t_a + k h, not a running sum (no drift)
    cur = signs.copy()
    off = np.zeros(n_g) if offsets is None else offsets
    shift = np.concatenate([off, np.zeros(2 * n_g)])
    ladder_t = flow.ladder.T
    vals_b = flow.ladder @ z_b - shift
    while t_b < t_end:
        if deadline is not None and time.monotonic() > deadline:
            raise Deadline(t_b)
        steps = min(BLOCK, int(np.ceil((t_end - t_b) / h - 1e-12)))
        steps = max(steps, 1)
        if steps > 1 and t_a + h * (done + steps) > t_end:
            # The last step is a partial one: leave it to a block of its own, so that its
            # exact end (a separate exponential) is computed only if no crossing comes first.
            steps -= 1
        taus = t_a + h * (done + np.arange(steps + 1))
        taus[0] = t_b
        last_full = taus[-1] <= t_end
        Z = flow.block(z_b, steps)
        if not last_full:
            # The final step is shorter: recompute its end exactly.
            Z[-1] = flow.propagate(z_b if steps == 1 else Z[-2], t_end - taus[-2])
            taus[-1] = t_end
        if not np.isfinite(Z[-1]).all():
            raise SimulationError(f"the state is not finite by t={taus[-1]:.12g}: the flow of "
                                  f"mode {flow.mode.name} diverges")
        V = np.empty((steps + 1, 3 * n_g))
        V[0] = vals_b
        np.subtract(Z @ ladder_t, shift, out=V[1:])
        g = V[:, :n_g]
        for j, guards in _flag_steps(V, n_g, taus, cur):
            z_j = z_b if j == 0 else Z[j - 1]
            found = []
            for i in guards:
                s_start = cur[i] if j == 0 else _sign(g[j, i], cur[i])
                hit = _first_crossing(flow, i, z_j, taus[j], taus[j + 1] - taus[j],
                                      s_start, directions[i], off[i], Z[j],
                                      (V[j, i::n_g].tolist(), V[j + 1, i::n_g].tolist()))
                if hit is not None:
                    found.append(hit)
            if found:
                found.sort(key=lambda c: c.t)
                tol = 1e-12 * max(1.0, abs(found[0].t))
                return [c for c in found if c.t <= found[0].t + tol]
        # No event in this block: advance, keeping the tracked signs.
        last = V[-1, :n_g]
        cur = np.where(last != 0.0, np.sign(last), cur)
        t_b, z_b = taus[-1], Z[-1]
        done += steps
        vals_b = V[-1]
    return None


def _sign(value: float, fallback: float) -> float:
    return float(np.sign(value)) if value != 0.0 else fallback


def _flag_steps(V: np.ndarray, n_g: int, taus: np.ndarray, cur: np.ndarray
                ) -> Iterator[tuple[int, list[int]]]:
    """Steps on which a guard might cross, in order: ``(step, [guard, ...])``.

    ``V`` holds ``[g, g', g'']`` of every guard at the step ends, shape (steps+1, 3 n_g).
    The rule is :func:`_flag_steps_dense`'s; without a guard at zero on the
    block (the usual case) it is applied in scalar arithmetic to the steps
    where something changes sign, lazily: the search stops at the first
    step with a crossing, so later steps are not examined.
    """
    S = np.sign(V)
    sg = S[:, :n_g]
    sg[0] = np.where(cur != 0, cur, sg[0])
    change = S[:-1] * S[1:] < 0  # sign changes of g (tracked sign at the start), g', g''
    if not sg[1:].all():  # a guard exactly at zero at some step end
        flags = _flag_steps_dense(V, n_g, taus, S, change, True)
        if flags is not None:
            for j in np.flatnonzero(flags.any(axis=1)).tolist():
                yield j, np.flatnonzero(flags[j]).tolist()
        return
    rows = np.flatnonzero(change.any(axis=1)).tolist()
    if not rows:
        return  # the common case: nothing changes sign on this block
    A = np.abs(V).tolist()
    ch = change[rows].tolist()
    for j, c in zip(rows, ch, strict=True):
        a, b = A[j], A[j + 1]
        h = float(taus[j + 1] - taus[j])
        hit = []
        for i in range(n_g):
            cross, turn, inflect = c[i], c[n_g + i], c[2 * n_g + i]
            if not (cross or turn or inflect):
                continue
            ag_a, ag_b = a[i], b[i]
            a1_a, a1_b = a[n_g + i], b[n_g + i]
            a2_a, a2_b = a[2 * n_g + i], b[2 * n_g + i]
            reach = ag_a <= a1_a * h * 1.01 and ag_b <= a1_b * h * 1.01
            reach1 = a1_a <= a2_a * h * 1.01 and a1_b <= a2_b * h * 1.01
            g_small = ag_a <= (a1_a + a2_a * h) * h * 1.01
            if cross or (turn and (reach or inflect)) or (inflect and reach1 and g_small):
                hit.append(i)
        if hit:
            yield j, hit


def _flag_steps_dense(V: np.ndarray, n_g: int, taus: np.ndarray, S: np.ndarray,
                      change: np.ndarray, zeros: bool) -> np.ndarray | None:
    """The flag rule on whole arrays: shape (steps, n_g), None if nothing is flagged.

    ``S`` is ``sign(V)`` with the tracked signs in its first row, ``change``
    the sign changes between consecutive rows.
    """
    sg = S[:, :n_g]
    # Sign change of g (zeros carry the previous sign: a touch is not a crossing).
    if zeros:
        idx = np.where(sg != 0, np.arange(len(sg))[:, None], 0)
        np.maximum.accumulate(idx, axis=0, out=idx)
        filled = sg[idx, np.arange(n_g)]
    else:
        filled = sg
    cross = filled[:-1] * filled[1:] < 0 if zeros else change[:, :n_g]
    # Possible double crossing: g' changes sign and the slope bound cannot exclude zero.
    turn = change[:, n_g:2 * n_g]
    inflect = change[:, 2 * n_g:]
    if not (turn.any() or inflect.any()):
        return cross if cross.any() else None
    h = np.diff(taus)[:, None]
    A = np.abs(V)
    ag, ag1, ag2 = A[:, :n_g], A[:, n_g:2 * n_g], A[:, 2 * n_g:]
    reach = (ag[:-1] <= ag1[:-1] * h * 1.01) & (ag[1:] <= ag1[1:] * h * 1.01)
    reach1 = (ag1[:-1] <= ag2[:-1] * h * 1.01) & (ag1[1:] <= ag2[1:] * h * 1.01)
    g_small = (ag[:-1] <= (ag1[:-1] + ag2[:-1] * h) * h * 1.01)
    flags = cross | (turn & (reach | inflect)) | (inflect & reach1 & g_small)
    return flags if flags.any() else None


def _first_crossing(flow: ModeFlow, i: int, z: np.ndarray, t0: float, h: float,
                    s_start: float, wanted: set[int], offset: float = 0.0,
                    z_end: np.ndarray | None = None,
                    known: tuple[list[float], list[float]] | None = None) -> Crossing | None:
    """First crossing of guard ``i - offset`` on ``[t0, t0+h]`` in a wanted direction.

    ``z_end`` is the search's own state at the step end: reusing it keeps the
    end value identical to the one that flagged the step (a fresh ``expm``
    can round a value of 1e-16 to 0 and lose a crossing right at the end).

    Inside the step the guard and the state come from the Taylor series of
    the exact flow about the step start (:class:`~pwsys.core.flow.Series`),
    ``g(tau) = sum_k (row M^k z / k!) tau^k``: every evaluation of the root
    search is a polynomial, not a matrix exponential. A mode whose series
    does not converge fast on a step falls back to ``expm``.

    ``known`` holds ``[g - offset, g', g'']`` at the step start and end as the
    search computed them (with ``z_end``): the step is judged on the very
    values that flagged it.
    """
    rows, abs_row = flow.info.guard_rows[i]
    ser = flow.series
    if ser is not None and h <= ser.tau_max * (1 + 1e-9):
        f, state = _series_evaluators(flow, i, rows, z, h, offset, z_end, known)
    else:
        f, state = _expm_evaluators(flow.M, rows, z, h, offset, z_end)

    ends = [0.0, h]
    # Split at the zero of g'' and then at the zeros of g': g is monotone on each piece.
    if f(0.0, 2) * f(h, 2) < 0:
        ends.insert(1, brentq(f, 0.0, h, args=(2,), xtol=XTOL))
    cuts = [0.0]
    extrema = set()
    for a, b in zip(ends[:-1], ends[1:], strict=True):
        fa, fb = f(a, 1), f(b, 1)
        if fa * fb < 0:
            cuts.append(brentq(f, a, b, args=(1,), xtol=XTOL))
            extrema.add(cuts[-1])
        cuts.append(b)
    # An extremum within rounding of zero is a touch (grazing), not two crossings.
    touch = 64 * EPS * float(abs_row @ np.abs(z)) + abs(offset) * 4 * EPS
    cs = s_start
    ga = f(0.0, 0)
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        gb = f(b, 0)
        sb = _sgn(gb)
        if abs(gb) <= touch and (b in extrema or abs(f(b, 1)) * h <= touch):
            sb = cs
        if sb != 0 and cs != 0 and sb != cs:
            if _sgn(ga) == -sb:
                root = _right_root(f, a, b, sb, lambda tau: float(rows[0] @ state(tau)) - offset)
            else:
                root = a
            direction = int(sb)
            if direction in wanted:
                return Crossing(i, t0 + root, direction, state(root))
        if sb != 0:
            cs = sb
        ga = gb
    return None


def _expm_evaluators(M: np.ndarray, rows: np.ndarray, z: np.ndarray, h: float, offset: float,
                     z_end: np.ndarray | None):
    """Guard ``f(tau, k)`` (k-th derivative) and ``state(tau)`` by ``expm`` (the fallback)."""
    memo: dict[float, np.ndarray] = {} if z_end is None else {h: z_end}

    def state(tau: float) -> np.ndarray:
        if tau == 0.0:
            return z
        s = memo.get(tau)
        if s is None:
            s = memo[tau] = scipy.linalg.expm(M * tau) @ z
        return s

    def f(tau: float, k: int) -> float:
        v = float(rows[k] @ state(tau))
        return v - offset if k == 0 else v

    return f, state


def _sgn(x: float) -> float:
    """``np.sign`` of a Python float, without the ufunc call."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else (0.0 if x == 0.0 else x))


def _series_evaluators(flow: ModeFlow, i: int, rows: np.ndarray, z: np.ndarray, h: float,
                       offset: float, z_end: np.ndarray | None,
                       known: tuple[list[float], list[float]] | None = None):
    """Guard ``f(tau, k)`` and ``state(tau)`` on one step from its Taylor series.

    At ``tau = 0`` and at the step end (``z_end``) the values are the rows
    times the search's own states, exactly as in the search itself (``known``:
    the search's values, else computed here the same way).
    """
    ser = flow.series
    a = (flow.guard_series[i] @ z).tolist()  # row M^k z / k!
    # Derivative coefficients k a_k and k (k-1) a_k (exact integer factors, as in
    # numpy's elementwise products), built only if a derivative is asked inside the
    # step: the usual crossing needs only g there (the ends' values are known).
    coeffs: list[list[float] | None] = [a[::-1], None, None]

    def _coeffs(kk: int) -> list[float]:
        c = coeffs[kk]
        if c is None:
            c = coeffs[kk] = ([a[k] * k for k in range(len(a) - 1, 0, -1)] if kk == 1 else
                              [a[k] * (k * (k - 1)) for k in range(len(a) - 1, 1, -1)])
        return c
    ends: dict[tuple[float, int], float] = {}  # f's values at the step ends
    if known is not None and z_end is not None:
        for tau, vals in ((0.0, known[0]), (h, known[1])):
            for kk in range(3):
                ends[(tau, kk)] = vals[kk]
    vecs: list[np.ndarray] = []
    memo: dict[float, np.ndarray] = {0.0: z} if z_end is None else {0.0: z, h: z_end}

    def state(tau: float) -> np.ndarray:
        s = memo.get(tau)
        if s is None:
            if not vecs:
                vecs.append(ser.vectors(z))
            s = memo[tau] = ser.powers(tau) @ vecs[0]
        return s

    def f(tau: float, kk: int) -> float:
        if tau == 0.0 or (tau == h and z_end is not None):
            v = ends.get((tau, kk))
            if v is None:
                v = float(rows[kk] @ state(tau))
                v = ends[(tau, kk)] = v - offset if kk == 0 else v
            return v
        v = 0.0
        for c in coeffs[0] if kk == 0 else _coeffs(kk):  # Horner
            v = v * tau + c
        return v - offset if kk == 0 else v

    return f, state


def _right_root(f, a: float, b: float, post_sign: float, g_state=None) -> float:
    """Root of ``f(., 0)`` in ``[a, b]`` on the post-crossing side.

    The state at an event must already be past the guard (``sign(g) ==
    post_sign`` or ``g == 0``): a root a hair before the crossing would make
    the new mode see a guard pointing back and bounce at once. ``g_state``
    evaluates the guard on the state that will be returned (default ``f``).
    """
    check = g_state if g_state is not None else (lambda tau: f(tau, 0))
    root = brentq(f, a, b, args=(0,), xtol=XTOL, rtol=4 * EPS)
    step = XTOL
    for _ in range(60):
        v = check(root)
        if v == 0.0 or np.sign(v) == post_sign or root >= b:
            return root
        root = min(b, root + step)
        step *= 2.0
    return root
