"""Exact statistics of a piece of trajectory: max, min, mean and rms of every signal.

Computed from a run's segments (the exact flow of one mode each), so nothing
depends on a sampling grid:

* **mean and rms** are Gauss-Legendre sums, :data:`NODES` nodes on every search
  step (half a radian of the mode's fastest eigenvalue): the squares of
  quadratic signals reach four times that rate, where the rule's error is
  ~1e-15 of the integrand; exact to rounding otherwise.
* **max and min** are located like events: an interior extremum of ``y`` is a
  sign change of ``y'``, found by the event search's own flag rule on
  ``y', y'', y'''`` at the step ends and its polynomial crossing on the Taylor
  series of the flow (:func:`pwsys.core.kernel.search.poly_roots`). Segment
  ends (left and right limits at events) and the step samples are candidates
  too. A flagged step is refined only if its best sample plus a curvature bound
  (the gap between samples and ``|y''|``) could beat the best sample of the
  whole interval, so a step that cannot hold the extremum costs nothing.

Signals are affine (``rows @ z``) or quadratic (``z^T Q z``) per mode, as sparse
terms ``c z[a] z[b]`` (an affine entry pairs with the constant input ``z[n] = 1``);
their derivatives along the flow follow from the product rule with ``z' = M z``.
A general signal (``abs(v)``, an output of a smoothed model) has no such form:
its statistics come from dense samples (:func:`sampled_stats`), to the accuracy
of the sampling.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..core import kernel
from ..core.kernel.flow import prepare_mode, propagate
from ..core.kernel.linalg import (
    EPS,
    copy_into,
    generator_state,
    horner_vec,
    matvec,
    sign,
    sign_or,
    taylor,
)
from ..core.kernel.search import flagged, poly_roots
from ..core.numeric import AFFINE, GENERAL, QUADRATIC, NumericModel

NODES = 7  # Gauss-Legendre nodes per search step
GAUSS_X, GAUSS_W = np.polynomial.legendre.leggauss(NODES)
_SAMPLE_POS = np.sort(np.concatenate(([0.0], 0.5 * (GAUSS_X + 1.0), [1.0])))
GAP = float(np.max(np.diff(_SAMPLE_POS)))  # widest gap between a step's samples, over h
SAMPLES = 4000  # per period, for general signals and smoothed orbits


class OutputStats(NamedTuple):
    """Steady-state statistics of one signal over an interval (an immutable record:
    a sweep makes one per signal and point)."""

    max: float
    min: float
    mean: float
    rms: float

    def as_dict(self) -> dict[str, float]:
        return {"max": self.max, "min": self.min, "mean": self.mean, "rms": self.rms}


# ------------------------------------------------------------------ signal data
def signal_data(model: NumericModel, k: int = 0) -> tuple:
    """The statistics kernel's view of set ``k``'s signals (kept with the model).

    ``(kind, ptr, ta, tb, tc, nodes, ready)``: every affine or quadratic signal
    of every mode as sparse terms ``c z[a] z[b]`` (signal ``s`` of mode ``m`` in
    ``ptr[m, s]:ptr[m, s + 1]``; an affine entry pairs with the constant input
    ``z[n] = 1``), and the mode's propagators to the Gauss nodes of a step (made
    on first visit). The terms of all the model's sets are made at once and kept with
    every subset (a sweep's chunk makes them for all its points).
    """
    key = ("signals", k)
    sg = model.cache.get(key)
    if sg is None:
        ptr, ta, tb, tc, nodes, ready = signal_terms(model)
        sg = model.cache[key] = (model.structure.signal_kind, ptr[k], ta[k], tb[k], tc[k],
                                 nodes[k], ready[k])
    return sg


def signal_terms(model: NumericModel) -> tuple:
    """The signals' terms of every parameter set, ``(ptr, ta, tb, tc, nodes, ready)`` with
    leading axis K (see :func:`signal_data`), kept with the model and its subsets."""
    return model.per_set("signal terms", _signal_terms)


def _signal_terms(model: NumericModel) -> tuple:
    st = model.structure
    return _signal_pack(np.ascontiguousarray(model.signal_rows),
                        np.ascontiguousarray(model.signal_quads), st.signal_kind, st.n)


@njit(cache=True)
def _signal_pack(rows, quads, kind, n):
    """The sparse terms of every parameter set's signals (leading axis ``K``; a set's
    terms in ``ta[k, :count]``...), and room for the node propagators."""
    K, nm, n_sig, N = rows.shape
    most = 0
    for k in range(K):
        most = max(most, _term_count(rows[k], quads[k], kind))
    ptr = np.zeros((K, nm, n_sig + 1), dtype=np.int64)
    ta = np.zeros((K, most), dtype=np.int64)
    tb = np.zeros((K, most), dtype=np.int64)
    tc = np.zeros((K, most))
    for k in range(K):
        t = 0
        for m in range(nm):
            for s in range(n_sig):
                ptr[k, m, s] = t
                for i in range(N):
                    if kind[m, s] == AFFINE:
                        if rows[k, m, s, i] != 0.0:
                            ta[k, t], tb[k, t], tc[k, t] = i, n, rows[k, m, s, i]
                            t += 1
                    elif kind[m, s] == QUADRATIC:
                        for j in range(i, N):
                            if quads[k, m, s, i, j] != 0.0 or quads[k, m, s, j, i] != 0.0:
                                c = quads[k, m, s, i, i] if i == j else (
                                    quads[k, m, s, i, j] + quads[k, m, s, j, i])
                                ta[k, t], tb[k, t], tc[k, t] = i, j, c
                                t += 1
            ptr[k, m, n_sig] = t
    nodes = np.empty((K, nm, N, N, NODES))  # see _prepare_nodes
    ready = np.zeros((K, nm), dtype=np.bool_)
    return ptr, ta, tb, tc, nodes, ready


@njit(cache=True)
def _term_count(rows, quads, kind):
    nm, n_sig, N = rows.shape
    count = 0
    for m in range(nm):
        for s in range(n_sig):
            for i in range(N):
                if kind[m, s] == AFFINE:
                    if rows[m, s, i] != 0.0:
                        count += 1
                elif kind[m, s] == QUADRATIC:
                    for j in range(i, N):
                        if quads[m, s, i, j] != 0.0 or quads[m, s, j, i] != 0.0:
                            count += 1
    return count


@njit(cache=True)
def _value(lo, hi, ta, tb, tc, z):
    """A signal (terms ``lo:hi``) at the state ``z``."""
    acc = 0.0
    for t in range(lo, hi):
        acc += tc[t] * z[ta[t]] * z[tb[t]]
    return acc


@njit(cache=True)
def _ladder(lo, hi, ta, tb, tc, n, z, w, u, v, out):
    """``y`` and its first three time derivatives along the flow, from the state and its
    derivatives ``w``, ``u``, ``v`` (``M z``, ``M^2 z``, ``M^3 z``): the product rule on
    every term.

    A term with the constant input (``b = n``: ``z[b] = 1``, ``w[b] = u[b] = v[b] = 0``)
    skips its products with one and zero: the same sums (up to the sign of a zero)."""
    y0, y1, y2, y3 = 0.0, 0.0, 0.0, 0.0
    for t in range(lo, hi):
        a, b, c = ta[t], tb[t], tc[t]
        if b == n:
            y0 += c * z[a]
            y1 += c * w[a]
            y2 += c * u[a]
            y3 += c * v[a]
            continue
        za, zb, wa, wb, ua, ub = z[a], z[b], w[a], w[b], u[a], u[b]
        y0 += c * za * zb
        y1 += c * (wa * zb + za * wb)
        y2 += c * (ua * zb + 2.0 * wa * wb + za * ub)
        y3 += c * (v[a] * zb + 3.0 * (ua * wb + wa * ub) + za * v[b])
    out[0], out[1], out[2], out[3] = y0, y1, y2, y3


@njit(cache=True)
def _ladders(kind, ptr, ta, tb, tc, n, m, z, w, u, v, lad):
    """:func:`_ladder` of every affine or quadratic signal of mode ``m``, into ``lad[i]``."""
    for i in range(kind.shape[1]):
        if kind[m, i] != GENERAL:
            _ladder(ptr[m, i], ptr[m, i + 1], ta, tb, tc, n, z, w, u, v, lad[i])


@njit(cache=True)
def _prepare_nodes(T, H, nodes, ready, m):
    """Mode ``m``'s propagators to the Gauss nodes of a whole step, the node last:
    ``nodes[m, j, i, q]`` is entry ``(i, j)`` of node ``q``'s (so that
    :func:`_node_states` runs over contiguous memory)."""
    if ready[m]:
        return
    K, N = T.shape[1], T.shape[2]
    h = H[m]
    tau = np.empty(NODES)
    for q in range(NODES):
        tau[q] = 0.5 * h * (1.0 + GAUSS_X[q])
    e = np.empty(NODES)
    for i in range(N):
        for j in range(N):
            # Horner's sum of every node at once: independent chains side by side.
            top = T[m, K - 1, i, j]
            for q in range(NODES):
                e[q] = top
            for kk in range(K - 2, -1, -1):
                c = T[m, kk, i, j]
                for q in range(NODES):
                    e[q] = e[q] * tau[q] + c
            for q in range(NODES):
                nodes[m, j, i, q] = e[q]
    ready[m] = True


@njit(cache=True)
def _node_states(nodes_m, z, ZQ):
    """The states at a whole step's Gauss nodes, ``ZQ[:, q] = E_q z``: the sums of
    :func:`~pwsys.core.kernel.linalg.matvec` in its order, all nodes at once."""
    N = z.shape[0]
    for i in range(N):
        for q in range(NODES):
            ZQ[i, q] = 0.0
    for j in range(N):
        zj = z[j]
        if zj != 0.0:
            for i in range(N):
                for q in range(NODES):
                    ZQ[i, q] += nodes_m[j, i, q] * zj


@njit(cache=True)
def _node_states_series(V, tq, ZQ):
    """The states at the Gauss nodes ``tq`` of a partial step from its series ``V``
    (:func:`~pwsys.core.kernel.linalg.horner_vec` per node)."""
    K, N = V.shape
    for q in range(NODES):
        tau = tq[q]
        for i in range(N):
            s = V[K - 1, i]
            for k in range(K - 2, -1, -1):
                s = s * tau + V[k, i]
            ZQ[i, q] = s


@njit(cache=True)
def _node_values(kind, ptr, ta, tb, tc, m, ZQ, Y):
    """Every affine or quadratic signal of mode ``m`` at the Gauss nodes,
    ``Y[i, q]``: :func:`_value`'s sums, a term at all nodes at once."""
    for i in range(kind.shape[1]):
        if kind[m, i] == GENERAL:
            continue
        for q in range(NODES):
            Y[i, q] = 0.0
        for t in range(ptr[m, i], ptr[m, i + 1]):
            a, b, c = ta[t], tb[t], tc[t]
            for q in range(NODES):
                Y[i, q] += c * ZQ[a, q] * ZQ[b, q]


@njit(cache=True)
def _step_count(H, t_lo, t_hi, seg_t, seg_mode, n_seg):
    total = 0
    for s in range(n_seg):
        a = max(seg_t[s, 0], t_lo)
        b = min(seg_t[s, 1], t_hi)
        if b > a:
            total += max(1, int(np.ceil((b - a) / H[seg_mode[s]] - 1e-12)))
    return total


@njit(cache=True)
def orbit_stats(pm, sg, t_lo, t_hi, seg_t, seg_mode, seg_z, n_seg):
    """Max, min, mean and rms of every affine or quadratic signal over ``[t_lo, t_hi]``:
    shape (4, n_sig); general signals are left out."""
    M, H, PHI, T, OMEGAS, n = pm[0], pm[1], pm[2], pm[3], pm[16], pm[17]
    kind, ptr, ta, tb, tc, nodes, ready = sg
    N = M.shape[1]
    K = T.shape[1]
    n_sig = kind.shape[1]
    out = np.zeros((4, n_sig))
    out[0, :] = -np.inf
    out[1, :] = np.inf
    S = _step_count(H, t_lo, t_hi, seg_t, seg_mode, n_seg)
    step_z = np.empty((S, N))
    step_t = np.empty(S)
    step_len = np.empty(S)
    step_mode = np.zeros(S, dtype=np.int64)  # rows past the last step: never flagged
    flag = np.zeros((S, n_sig), dtype=np.bool_)
    best = np.empty((S, n_sig, 2))  # best sample of the step: max of y, max of -y
    lad_end = np.empty((S, n_sig, 3))  # y', y'', y''' at the step end
    curv = np.empty((S, n_sig, 2))  # max |y''| and |y'''| at the step's ends
    y2_all = np.zeros(n_sig)  # max |y''| at any step end
    lad = np.empty((n_sig, 4))  # the ladder at the current step's start
    new = np.empty((n_sig, 4))  # ... and at its end
    prev = np.zeros(n_sig)  # tracked sign of y'
    z = np.empty(N)
    z_end = np.empty(N)
    w = np.empty(N)
    u = np.empty(N)
    v = np.empty(N)
    ZQ = np.empty((N, NODES))  # the states at the nodes, a column each
    Y = np.empty((n_sig, NODES))  # the signals there
    V = np.empty((K, N))
    tq = np.empty(NODES)
    wq = np.empty(NODES)
    j = 0
    for s in range(n_seg):
        a = max(seg_t[s, 0], t_lo)
        b = min(seg_t[s, 1], t_hi)
        if b <= a:
            continue
        m = seg_mode[s]
        prepare_mode(pm, m)
        _prepare_nodes(T, H, nodes, ready, m)
        Mm, PHIm, nodes_m = M[m], PHI[m], nodes[m]
        h = H[m]
        propagate(PHIm, T[m], h, seg_z[s], a - seg_t[s, 0], z)
        generator_state(OMEGAS, a, z, n)
        matvec(Mm, z, w)
        matvec(Mm, w, u)
        matvec(Mm, u, v)
        _ladders(kind, ptr, ta, tb, tc, n, m, z, w, u, v, lad)
        for i in range(n_sig):
            if kind[m, i] != GENERAL:
                prev[i] = sign_or(lad[i, 1], sign(lad[i, 2]))
        total = b - a
        k_steps = max(1, int(np.ceil(total / h - 1e-12)))
        for k in range(k_steps):
            s0 = k * h
            L = h if k < k_steps - 1 else total - s0
            if L <= 0.0:
                break
            full = L == h
            t_a = a + s0
            for q in range(NODES):
                tq[q] = 0.5 * L * (1.0 + GAUSS_X[q])
                wq[q] = 0.5 * L * GAUSS_W[q]
            if full:
                matvec(PHIm, z, z_end)
                _node_states(nodes_m, z, ZQ)
            else:
                taylor(Mm, z, V)
                horner_vec(V, L, z_end)
                _node_states_series(V, tq, ZQ)
            # The step end's input state is set exactly (no drift from step to step); at the
            # nodes the propagator's own rotation is exact to rounding.
            generator_state(OMEGAS, t_a + L, z_end, n)
            matvec(Mm, z_end, w)
            matvec(Mm, w, u)
            matvec(Mm, u, v)
            copy_into(step_z[j], z)
            step_t[j] = t_a
            step_len[j] = L
            step_mode[j] = m
            _node_values(kind, ptr, ta, tb, tc, m, ZQ, Y)
            _ladders(kind, ptr, ta, tb, tc, n, m, z_end, w, u, v, new)
            for i in range(n_sig):
                if kind[m, i] == GENERAL:
                    continue
                top, bot = lad[i, 0], lad[i, 0]
                i1, i2 = 0.0, 0.0
                for q in range(NODES):
                    y = Y[i, q]
                    wy = wq[q] * y
                    i1 += wy
                    i2 += wy * y
                    top = max(top, y)
                    bot = min(bot, y)
                top = max(top, new[i, 0])
                bot = min(bot, new[i, 0])
                out[2, i] += i1
                out[3, i] += i2
                out[0, i] = max(out[0, i], top)
                out[1, i] = min(out[1, i], bot)
                hit, prev[i] = flagged(prev[i], lad[i, 1], new[i, 1], lad[i, 2], new[i, 2],
                                       lad[i, 3], new[i, 3], L)
                flag[j, i] = hit
                best[j, i, 0] = top
                best[j, i, 1] = -bot
                lad_end[j, i, 0] = new[i, 1]
                lad_end[j, i, 1] = new[i, 2]
                lad_end[j, i, 2] = new[i, 3]
                curv[j, i, 0] = max(abs(lad[i, 2]), abs(new[i, 2]))
                curv[j, i, 1] = max(abs(lad[i, 3]), abs(new[i, 3]))
                y2_all[i] = max(y2_all[i], curv[j, i, 0])
            lad, new = new, lad  # the step end's ladder starts the next step
            copy_into(z, z_end)
            j += 1
    _refine(pm, kind, ptr, ta, tb, tc, step_z, step_t, step_len, step_mode, flag, best,
            lad_end, curv, y2_all, out)
    span = t_hi - t_lo
    for i in range(n_sig):
        out[2, i] /= span
        out[3, i] = np.sqrt(max(out[3, i] / span, 0.0))
    return out


@njit(cache=True)
def _refine(pm, kind, ptr, ta, tb, tc, step_z, step_t, step_len, step_mode, flag, best,
            lad_end, curv, y2_all, out):
    """The interior extrema of the flagged steps that could beat the best sample: the
    zeros of ``y'`` on the step's Taylor polynomial, located by the event search's
    polynomial crossing, then ``y`` there.

    The step with the best sample of each signal and side is refined first: its
    extremum is (nearly always) the true one, and the bound then rules out the other
    flagged steps without refining them. A refinement changes only its own signal
    and side, so both sides of a signal are decided before either is refined, and
    share its series.
    """
    M, T, n = pm[0], pm[3], pm[17]
    K, N = T.shape[1], M.shape[1]
    n_sig = kind.shape[1]
    S = step_mode.shape[0]
    V = np.empty((K, N))
    p = np.empty(K)
    c = np.empty((3, K - 1))
    zr = np.empty(N)
    roots = np.empty(4)  # a step's zeros of y' (at most one per monotone piece)
    dirs = np.empty(4)
    first = np.full((n_sig, 2), -1, dtype=np.int64)
    for jj in range(S):
        m = step_mode[jj]
        for i in range(n_sig):
            if flag[jj, i] and kind[m, i] != GENERAL:
                for side in range(2):
                    f = first[i, side]
                    if f < 0 or best[jj, i, side] > best[f, i, side]:
                        first[i, side] = jj
    want = np.zeros(2, dtype=np.bool_)
    for rnd in range(2):
        for jj in range(S):
            m = step_mode[jj]
            L = step_len[jj]
            have_v = False
            for i in range(n_sig):
                if not flag[jj, i] or kind[m, i] == GENERAL:
                    continue
                dev = GAP * GAP * L * L / 8.0 * (2.0 * (curv[jj, i, 0] + L * curv[jj, i, 1])
                                                  + 0.1 * y2_all[i])
                for side in range(2):
                    # round 0: the best steps; round 1: the others
                    top = out[0, i] if side == 0 else -out[1, i]
                    want[side] = ((first[i, side] == jj) == (rnd == 0)
                                  and not best[jj, i, side] + dev < top)
                if not (want[0] or want[1]):
                    continue
                if not have_v:
                    taylor(M[m], step_z[jj], V)
                    have_v = True
                lo_t, hi_t = ptr[m, i], ptr[m, i + 1]
                _series(lo_t, hi_t, ta, tb, tc, n, V, p)
                touch = _slopes(p, L, c)
                _extrema(pm, ta, tb, tc, lo_t, hi_t, n, V, L, step_t[jj], lad_end[jj, i], want,
                         i, out, c, touch, zr, roots, dirs)


@njit(cache=True)
def _slopes(p, L, c):
    """The derivatives ``y'``, ``y''``, ``y'''`` of the series ``p`` (on a step of length
    ``L``) as the rows of ``c``, and the touch tolerance of ``y'``.

    ``c`` has one column fewer than ``p``: ``y'`` has no term of ``p``'s top degree,
    and a zero leading coefficient is a no-op in a Horner sum (up to the sign of a
    zero), so every value of these polynomials is what the full width gives.
    """
    K = p.shape[0]
    for k in range(K - 1):
        c[0, k] = (k + 1) * p[k + 1]
    for d in range(1, 3):
        for k in range(K - 2):
            c[d, k] = (k + 1) * c[d - 1, k + 1]
        c[d, K - 2] = 0.0
    scale = 0.0
    for k in range(K - 1):
        scale = max(scale, abs(c[0, k]) * L ** k)
    return 64 * EPS * scale


@njit(cache=True)
def _extrema(pm, ta, tb, tc, lo_t, hi_t, n, V, L, t_a, lad_end, want, i, out, c, touch, zr,
             roots, dirs):
    """Signal ``i``'s interior maxima (``want[0]``) and minima (``want[1]``) on one step
    into ``out``: the zeros of its derivative (series ``c`` from :func:`_slopes`, exact
    values ``lad_end`` at the step end) by the polynomial search, then the signal there
    on the step's state series ``V``."""
    OMEGAS = pm[16]
    s_start = sign_or(c[0, 0], sign(c[1, 0]))
    # A maximum: y' crosses zero downwards; a minimum: upwards.
    found = poly_roots(c, L, lad_end, 0.0, 0.0, s_start, want[1], want[0], touch, roots,
                       dirs)
    for q in range(found):
        horner_vec(V, roots[q], zr)
        generator_state(OMEGAS, t_a + roots[q], zr, n)
        y = _value(lo_t, hi_t, ta, tb, tc, zr)
        if dirs[q] < 0.0:
            out[0, i] = max(out[0, i], y)
        else:
            out[1, i] = min(out[1, i], y)


@njit(cache=True)
def _series(lo, hi, ta, tb, tc, n, V, p):
    """Taylor coefficients ``p`` of a signal along a flow whose state series is ``V``
    (``z(tau) = sum_k V[k] tau^k``): a Cauchy product per term. The constant input
    ``z[n] = 1`` has no higher coefficients, so a term with it is one series (the same
    sums without their zero products)."""
    K = V.shape[0]
    for k in range(K):
        p[k] = 0.0
    for t in range(lo, hi):
        a, b, c = ta[t], tb[t], tc[t]
        if b == n:
            for k in range(K):
                p[k] += c * (V[k, a] * V[0, b])
            continue
        for k in range(K):
            acc = 0.0
            for q in range(k + 1):
                acc += V[q, a] * V[k - q, b]
            p[k] += c * acc


# ------------------------------------------------------------------ from Python
def segment_stats(model: NumericModel, seg_t: np.ndarray, seg_mode: np.ndarray,
                  seg_z: np.ndarray, t0: float, t1: float) -> dict[str, OutputStats]:
    """Max, min, mean and rms of every state and output over ``[t0, t1]``.

    Parameters
    ----------
    model : NumericModel
        One parameter set, the one the segments belong to.
    seg_t, seg_mode, seg_z : ndarray
        The run's segments (:class:`~pwsys.core.engine.RunRecord`); they must
        cover ``[t0, t1]`` (pieces outside are clipped).
    t0, t1 : float
        The interval (e.g. one period of an orbit).
    """
    st = model.structure
    if st.smooth:
        table = np.full((4, len(st.signal_names)), np.nan)
    else:
        pm = kernel.pack_of(model, 0)
        table = orbit_stats(pm, signal_data(model), float(t0), float(t1),
                            np.ascontiguousarray(seg_t), np.ascontiguousarray(seg_mode),
                            np.ascontiguousarray(seg_z), len(seg_mode))
    general = list(st.general_signals)
    if general:
        sampled = _sampled_general(model, seg_t, seg_mode, seg_z, t0, t1)
        table[:, general] = sampled[:, general]
    return signal_stats(model, table.tolist())


def signal_stats(model: NumericModel, table: list[list[float]], k: int = 0
                 ) -> dict[str, OutputStats]:
    """The statistics of every signal by name from :func:`orbit_stats`' table of set ``k``
    as lists (rows max, min, mean, rms; modified in place): a form that is never negative
    has its minimum and mean below zero by rounding set to zero."""
    for i in _never_negative(model, table, k):
        table[1][i] = max(table[1][i], 0.0)
        table[2][i] = max(table[2][i], 0.0)
    return dict(zip(model.structure.signal_names,
                    map(OutputStats._make, zip(*table, strict=True)),
                    strict=True))


def guard_extrema(model: NumericModel, seg_t: np.ndarray, seg_mode: np.ndarray,
                  seg_z: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Max and min of every guard of every mode over the time the segments spend in that
    mode within ``[t0, t1]``: shape (n_modes, gm, 2), NaN for a mode not visited.

    Exact like the output statistics (a guard is an affine signal of its mode): how
    close an orbit comes to a switching surface it does not cross, the test function
    of grazing.
    """
    st = model.structure
    G = np.ascontiguousarray(model.guards[0])
    nm, gm, N = G.shape
    out = np.full((nm, gm, 2), np.nan)
    if gm == 0:
        return out
    kind = np.full((nm, gm), AFFINE, dtype=np.int64)
    sg = (kind, *(a[0] for a in _signal_pack(G[None], np.zeros((1, nm, gm, N, N)), kind,
                                             st.n)))
    pm = kernel.pack_of(model, 0)
    seg_t, seg_mode, seg_z = (np.ascontiguousarray(a) for a in (seg_t, seg_mode, seg_z))
    for m in np.unique(seg_mode).tolist():
        sel = np.flatnonzero(seg_mode == m)
        table = orbit_stats(pm, sg, float(t0), float(t1), seg_t[sel], seg_mode[sel],
                            seg_z[sel], len(sel))
        if np.isfinite(table[0]).any():
            out[m, :, 0] = table[0]
            out[m, :, 1] = table[1]
    return out


def _semidefinite(ta: np.ndarray, tb: np.ndarray, tc: np.ndarray, N: int) -> bool:
    """Whether the form ``sum c z[a] z[b]`` is positive semidefinite: the necessary
    conditions on its diagonal and 2x2 minors first (they settle an indefinite power
    ``Te*w1`` at once), then the eigenvalues."""
    diag = np.zeros(N)
    np.add.at(diag, ta[ta == tb], tc[ta == tb])
    if np.any(diag < 0):
        return False
    off = ta != tb
    if np.any(tc[off] ** 2 / 4 > diag[ta[off]] * diag[tb[off]]):
        return False
    Q = np.diag(diag)
    np.add.at(Q, (ta[off], tb[off]), tc[off] / 2)
    np.add.at(Q, (tb[off], ta[off]), tc[off] / 2)
    w = np.linalg.eigvalsh(Q)
    return bool(w.min() >= -1e-12 * max(1.0, float(np.abs(w).max())))


def _never_negative(model: NumericModel, table: list[list[float]], k: int = 0) -> list[int]:
    """The signals with a negative minimum in ``table`` (its rows max, min, ... as lists)
    whose form is positive semidefinite in every mode (``c2*(v2 - v1)**2``: never
    negative, the minimum below zero is rounding). Checked only where a minimum is
    negative by rounding (a form that is semidefinite cannot be computed more negative
    than that), so a sweep pays nothing for it (the test is on plain floats: a few
    signals, where numpy's calls would cost more)."""
    small: list[int] = []
    lows = table[1]
    if any(bot != bot for bot in lows):  # NaN: a motion that is not finite
        return small
    for i, (top, bot) in enumerate(zip(table[0], lows, strict=True)):
        if bot < 0.0:
            scale = abs(top)
            if scale <= 1.0:  # (NaN stays NaN: not small)
                scale = 1.0
            if -bot <= 1e-8 * scale:
                small.append(i)
    if not small:
        return small
    kind, ptr, ta, tb, tc = signal_data(model, k)[:5]
    n_modes = kind.shape[0]
    N = model.N
    out = []
    for i in small:
        ok = True
        for m in range(n_modes):
            lo, hi = ptr[m, i], ptr[m, i + 1]
            if kind[m, i] == GENERAL or (hi > lo and kind[m, i] != QUADRATIC):
                ok = False
                break
            if hi > lo and not _semidefinite(ta[lo:hi], tb[lo:hi], tc[lo:hi], N):
                ok = False
                break
        if ok:
            out.append(i)
    return out


def segment_states(model: NumericModel, seg_t: np.ndarray, seg_mode: np.ndarray,
                   seg_z: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The exact augmented states at the sorted times ``t`` on a run's segments, and the
    mode of each (shape ``(len(t), N)`` and ``(len(t),)``); times past the last segment
    take its end state."""
    pm = kernel.pack_of(model, 0)
    Z = np.empty((len(t), model.N))
    done = kernel.sample_states(pm, np.ascontiguousarray(seg_t), np.ascontiguousarray(seg_mode),
                                np.ascontiguousarray(seg_z), len(seg_mode), t, 0, Z)
    if done < len(t):  # the interval's end: the last segment's end state
        a, b = seg_t[-1]
        end = np.empty(model.N)
        propagate(pm[2][seg_mode[-1]], pm[3][seg_mode[-1]], pm[1][seg_mode[-1]], seg_z[-1],
                  b - a, end)
        Z[done:] = end
        Z[done:, model.n:] = model.generator(t[done:])
    idx = np.searchsorted(seg_t[:, 1], t, side="right").clip(0, len(seg_mode) - 1)
    return Z, np.asarray(seg_mode)[idx].astype(np.int64)


def _sampled_general(model: NumericModel, seg_t: np.ndarray, seg_mode: np.ndarray,
                     seg_z: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Statistics of every signal from dense exact samples of the segments (4, n_sig)."""
    from ..core.simulate import sample_times

    try:
        period = model.forcing_period()
    except Exception:  # noqa: BLE001 - an unforced model: sample the span
        period = t1 - t0
    count = max(2, int(np.ceil((t1 - t0) / period * SAMPLES)))
    t = sample_times(t0, t1, (t1 - t0) / count)
    Z, modes = segment_states(model, seg_t, seg_mode, seg_z, t)
    Y = np.empty((len(t), len(model.structure.signal_names)))
    for m in np.unique(modes).tolist():
        sel = modes == m
        Y[sel] = model.signals(m, Z[sel])
    return sampled_stats(t, Y)


def sampled_stats(t: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Max, min, mean and rms of sampled signals ``Y`` (samples by rows) at times ``t``:
    extrema of the samples, Simpson's rule for the means. Shape (4, n_sig)."""
    from scipy.integrate import simpson

    span = t[-1] - t[0]
    out = np.empty((4, Y.shape[1]))
    out[0] = Y.max(axis=0)
    out[1] = Y.min(axis=0)
    out[2] = simpson(Y, x=t, axis=0) / span
    out[3] = np.sqrt(np.maximum(simpson(Y * Y, x=t, axis=0) / span, 0.0))
    return out


def mode_fractions(model: NumericModel, seg_t: np.ndarray, seg_mode: np.ndarray, t0: float,
                   t1: float) -> dict[str, float]:
    """Fraction of ``[t0, t1]`` spent in each mode."""
    shares = mode_shares(np.ascontiguousarray(seg_t), np.ascontiguousarray(seg_mode),
                         float(t0), float(t1), model.structure.n_modes)
    return dict(zip(model.mode_names, shares.tolist(), strict=True))


@njit(cache=True)
def mode_shares(seg_t, seg_mode, t0, t1, n_modes):
    """Fraction of ``[t0, t1]`` the segments spend in each mode, shape (n_modes,)."""
    share = np.zeros(n_modes)
    for k in range(seg_mode.shape[0]):
        share[seg_mode[k]] += min(max(seg_t[k, 1], t0), t1) - min(max(seg_t[k, 0], t0), t1)
    span = t1 - t0
    for m in range(n_modes):
        share[m] /= span
    return share


__all__ = ["OutputStats", "guard_extrema", "mode_fractions", "mode_shares", "orbit_stats",
           "sampled_stats", "segment_stats", "signal_stats"]
