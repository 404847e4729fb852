"""The event loop: a run of a hybrid model, read as a statechart interpreter reads.

One pass of :func:`run`'s loop is one mode visit, in named phases:

1. **enter** (:func:`enter`): the effective sign of every guard at the entry
   state; a crossing that was just taken, or one no rule accepted, counts as
   past (the surface just crossed cannot fire again at once);
2. **immediate** (:func:`immediate`): on entry, a transition whose guard sits
   at zero and points out fires at once (at the initial state, also one
   already beyond zero on its firing side);
3. **search** (:func:`pwsys.core.kernel.search.search`): the earliest crossings;
4. **choose** (:func:`choose`): among simultaneous crossings, the rule that
   fires, by priority (its direction and condition must hold); crossings no
   rule accepts are passed and the mode goes on, except where a rule must accept
   them (a composed model's event with no consistent continuation stops the run);
5. **fire** (:func:`fire`): the reset, the saltation matrix into the
   sensitivity, the transition recorded;
6. **bookkeeping** (:func:`bookkeeping`): transitions at one instant (an
   event loop), Zeno accumulation, the event budget.

The loop is resumable: everything it carries from one pass to the next lives
in the run state ``rs`` (see :func:`new_state`), so it can stop at the top of
a pass -- a full record buffer, a search that used its step budget -- and go
on from there when called again. The caller checks the wall clock between
calls and drains the buffers.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .flow import prepare_mode, propagate_mat
from .linalg import EPS, copy_into, copy_matrix, dot, generator_state, matmul, matvec, sign
from .search import FOUND, NONE, entry_signs, search, workspace

# Statuses of a call.
COMPLETED, PAUSED, MAX_EVENTS, STUCK, ZENO, DIVERGED, ESCAPED, INCONSISTENT, UNEXPLORED = range(9)

# Integer run state (ist).
MODE, ENTERING, INITIAL, SAME, CROSSED, BACK, BACK_MODE, SALT, N_RECENT, RECENT_POS, \
    EVENTS, PAUSE, ESCAPE = range(13)
# Float run state (fst).
TIME, CROSSED_DIR, BACK_T, BACK_DIR, SALT_T, SALT_RATE, ZENO_LIMIT, ZENO_COUNT = range(8)
# Vectors of the run state (vst rows).
CROSSED_ROW, BACK_ROW, F_MINUS, SALT_G = range(4)
# Pack fields (pwsys.core.kernel.pack_of).
P_M, P_H, P_PHI, P_T, P_L, P_NG, P_TP, P_TG, P_TD, P_TT, P_TR, P_CP, P_CR, P_CS, P_WANT, \
    P_G, P_OMEGAS, P_N = range(18)


def new_state(N: int, n: int, GM: int, ring: int) -> tuple:
    """Arrays of a run state: ``(z, J, J0, R_acc, ist, fst, vst, ov, ov_sign, recent)``
    (set by :func:`start` before each run; one state serves run after run)."""
    return (np.zeros(N), np.zeros((N, n)), np.zeros((N, n)), np.zeros((N, N)),
            np.zeros(13, dtype=np.int64), np.zeros(8), np.zeros((4, N)),
            np.zeros(max(GM, 1), dtype=np.bool_), np.zeros(max(GM, 1)),
            np.zeros(max(ring, 12)))


@njit(cache=True)
def start(pm, rs, t0, x0, m0):
    """Put the run state at the start ``(t0, x0, m0)`` of a new run (the generator's state
    from ``t0``, the sensitivity the identity)."""
    z, J, J0, R_acc, ist, fst, vst, ov, ov_sign, recent = rs
    n = pm[P_N]
    N = z.shape[0]
    for i in range(n):
        z[i] = x0[i]
    generator_state(pm[P_OMEGAS], t0, z, n)
    J[:, :] = 0.0
    for i in range(n):
        J[i, i] = 1.0  # d z / d x0: the generator's start is not a variable
    J0[:, :] = 0.0
    R_acc[:, :] = 0.0
    for i in range(N):
        R_acc[i, i] = 1.0
    ist[:] = 0
    ist[ENTERING] = 1
    ist[INITIAL] = 1
    ist[MODE] = m0
    fst[:] = 0.0
    fst[TIME] = t0
    vst[:, :] = 0.0
    ov[:] = False
    ov_sign[:] = 0.0
    recent[:] = 0.0


@njit(cache=True)
def cond_ok(CP, CR, CS, r, z):
    """Whether rule ``r``'s condition (affine comparisons joined by *and*) holds at ``z``."""
    for q in range(CP[r], CP[r + 1]):
        v = dot(CR[q], z)
        if CS[q]:
            if not v > 0.0:
                return False
        elif not v >= 0.0:
            return False
    return True


@njit(cache=True)
def rounding_rate(M, g, z):
    """The rate ``g M z`` of the guard row ``g`` along the flow at ``z`` if it is zero to
    the rounding of its terms (then also whether it is), else ``(0, False)``."""
    rate, scale = 0.0, 0.0
    for i in range(M.shape[0]):
        s, a = 0.0, 0.0
        for j in range(M.shape[1]):
            s += M[i, j] * z[j]
            a += abs(M[i, j] * z[j])
        rate += g[i] * s
        scale += abs(g[i]) * a
    if abs(rate) <= 64 * EPS * scale:
        return rate, True
    return 0.0, False


@njit(cache=True)
def enter(pm, rs, signs, at_zero, raw):
    """Phase 1: the guards' effective signs on entry to the current mode (``raw``: the
    side each is on at once, from where the search tracks it)."""
    z, ist, fst, vst, ov, ov_sign = rs[0], rs[4], rs[5], rs[6], rs[7], rs[8]
    m = ist[MODE]
    ng = pm[P_NG][m]
    G = pm[P_G]
    entry_signs(pm[P_M][m], pm[P_L][m], ng, z, fst[TIME], signs, at_zero, raw)
    for i in range(ng):
        if ov[i]:  # a crossing no rule accepted: its new side
            signs[i] = ov_sign[i]
            raw[i] = ov_sign[i]
            at_zero[i] = False
        ov[i] = False
    if ist[CROSSED]:
        # The surface just crossed is past in the new mode (parallel rows).
        row = vst[CROSSED_ROW]
        nr = np.sqrt(dot(row, row))
        for i in range(ng):
            if not at_zero[i]:
                continue
            d = dot(G[m, i], row)
            ng_ = np.sqrt(dot(G[m, i], G[m, i]))
            if abs(d) >= (1 - 1e-12) * nr * ng_ and d != 0.0:
                moving = signs[i]  # where the flow takes the guard from zero
                signs[i] = fst[CROSSED_DIR] * sign(d)
                raw[i] = signs[i]
                at_zero[i] = False
                # Brought to rest on the surface just crossed (its rate zero after the
                # reset) and pushed on through it by the flow: the state leaves the mode
                # without a transition (an impact with restitution 0 and no mode for the
                # resting contact). Not after a grazing stop straight back (CROSSED 2).
                if ist[CROSSED] == 1 and moving == signs[i] and \
                        rounding_rate(pm[P_M][m], G[m, i], z)[1]:
                    ist[ESCAPE] = i + 1
        ist[CROSSED] = 0


@njit(cache=True)
def immediate(pm, rs, signs, at_zero):
    """Phase 2: the rule that fires at once on entry, or -1."""
    z, ist = rs[0], rs[4]
    m = ist[MODE]
    TP, TG, TD, CP, CR, CS = pm[P_TP], pm[P_TG], pm[P_TD], pm[P_CP], pm[P_CR], pm[P_CS]
    for r in range(TP[m], TP[m + 1]):
        i = TG[r]
        beyond = ist[INITIAL] != 0 and TD[r] != 0
        if not (at_zero[i] or beyond) or signs[i] == 0.0:
            continue
        if TD[r] != 0 and TD[r] != signs[i]:
            continue
        if CP[r + 1] > CP[r] and not cond_ok(CP, CR, CS, r, z):
            continue
        return r
    return -1


@njit(cache=True)
def choose(pm, m, count, f_guard, f_dir, f_z):
    """Phase 4: ``(rule, crossing)`` that fires among simultaneous crossings, by priority,
    or ``(-1, -1)`` if no rule accepts any of them."""
    TP, TG, TD, CP, CR, CS = pm[P_TP], pm[P_TG], pm[P_TD], pm[P_CP], pm[P_CR], pm[P_CS]
    for r in range(TP[m], TP[m + 1]):
        for c in range(count):
            if f_guard[c] != TG[r]:
                continue
            if TD[r] != 0 and TD[r] != f_dir[c]:
                break
            if CP[r + 1] > CP[r] and not cond_ok(CP, CR, CS, r, f_z[c]):
                break
            return r, c
    return -1, -1


@njit(cache=True)
def fire(pm, rs, rule, imm, c_guard, c_dir, sensitivity, rec, counts):
    """Phase 5: take ``rule`` at the current time from the current state.

    ``S = R + (f+ - R f-) grad(g)^T / (grad(g) . f-)`` is chained into the
    sensitivity: the reset's Jacobian corrected for the shift of the event time
    with the state. Immediate transitions at the instant of a crossing share its
    time shift (one saltation with the combined reset); an immediate transition
    at the start keeps ``S = R``. Returns False if the new state is not finite.
    """
    M, TT, TR, TG, G, OMEGAS, n = (pm[P_M], pm[P_TT], pm[P_TR], pm[P_TG], pm[P_G],
                                   pm[P_OMEGAS], pm[P_N])
    z, J, J0, R_acc, ist, fst, vst = rs[0], rs[1], rs[2], rs[3], rs[4], rs[5], rs[6]
    seg_t, seg_mode, seg_z, tr_t, tr_rule, tr_imm, tr_zb, tr_za, tr_seg = rec
    N = z.shape[0]
    t = fst[TIME]
    src = ist[MODE]
    dst = TT[rule]
    z_new = np.empty(N)
    matvec(TR[rule], z, z_new)
    generator_state(OMEGAS, t, z_new, n)
    for q in range(N):
        if not np.isfinite(z_new[q]):
            return False
    if sensitivity:
        R = TR[rule]
        fm = np.empty(N)
        tmp = np.empty(N)
        if imm and ist[SALT] != 0 and fst[SALT_T] == t:
            copy_matrix(R_acc, matmul(R, R_acc))
            S = R_acc.copy()
            rate = fst[SALT_RATE]
            if rate != 0.0:
                matvec(M[dst], z_new, fm)
                matvec(R_acc, vst[F_MINUS], tmp)
                for a in range(N):
                    for b in range(N):
                        S[a, b] += (fm[a] - tmp[a]) * vst[SALT_G][b] / rate
            copy_matrix(J, matmul(S, J0))
        else:
            S = R.copy()
            ist[SALT] = 0
            if not imm:
                copy_into(vst[SALT_G], G[src, TG[rule]])
                matvec(M[src], z, vst[F_MINUS])
                rate = dot(vst[SALT_G], vst[F_MINUS])
                fst[SALT_RATE] = rate
                if rate != 0.0:
                    matvec(M[dst], z_new, fm)
                    matvec(R, vst[F_MINUS], tmp)
                    for a in range(N):
                        for b in range(N):
                            S[a, b] += (fm[a] - tmp[a]) * vst[SALT_G][b] / rate
                ist[SALT] = 1
                fst[SALT_T] = t
                copy_matrix(J0, J)
                copy_matrix(R_acc, R)
            copy_matrix(J, matmul(S, J))
    k = counts[1]
    tr_t[k] = t
    tr_rule[k] = rule
    tr_imm[k] = imm
    copy_into(tr_zb[k], z)
    copy_into(tr_za[k], z_new)
    tr_seg[k] = counts[0]
    counts[1] = k + 1
    ist[EVENTS] += 1
    copy_into(z, z_new)
    if imm:
        if ist[BACK] != 0 and ist[BACK_MODE] == dst and fst[BACK_T] == t:
            # Straight back into the mode just left (a grazing stop): its crossing is past.
            ist[CROSSED] = 2
            copy_into(vst[CROSSED_ROW], vst[BACK_ROW])
            fst[CROSSED_DIR] = fst[BACK_DIR]
        ist[BACK] = 0
        ist[SAME] += 1
    else:
        ist[CROSSED] = 1
        copy_into(vst[CROSSED_ROW], G[src, c_guard])
        fst[CROSSED_DIR] = c_dir
        ist[BACK] = 1
        ist[BACK_MODE] = src
        fst[BACK_T] = t
        copy_into(vst[BACK_ROW], vst[CROSSED_ROW])
        fst[BACK_DIR] = c_dir
    ist[MODE] = dst
    ist[ENTERING] = 1
    # The recent transition times (Zeno rules).
    recent = rs[9]
    ring = recent.shape[0]
    recent[ist[RECENT_POS]] = t
    ist[RECENT_POS] = (ist[RECENT_POS] + 1) % ring
    ist[N_RECENT] = min(ist[N_RECENT] + 1, ring)
    return True


@njit(cache=True)
def _recent(rs, k):
    """The ``k``-th most recent transition time (0: the last)."""
    recent, ist = rs[9], rs[4]
    ring = recent.shape[0]
    return recent[(ist[RECENT_POS] - 1 - k) % ring]


@njit(cache=True)
def zeno(rs, zeno_events, zeno_window):
    """Whether the recent transitions accumulate; their limit and count go to the state.

    ``zeno_events`` transitions at five or more distinct times within
    ``zeno_window``; or ten successive inter-event gaps each shorter than the
    last (ratio below 0.995), the last below ``1e3 zeno_window``: a geometric
    accumulation, whose limit is extrapolated. Both scales are the model's (the
    window), never the run's length: a long run is not more Zeno than a short one.
    """
    ist, fst = rs[4], rs[5]
    have = ist[N_RECENT]
    # Typed indices, not literals: numba would compile _recent once per literal value.
    i0, i10, i11 = np.int64(0), np.int64(10), np.int64(11)
    if have >= zeno_events and _recent(rs, i0) - _recent(rs, zeno_events - 1) <= zeno_window:
        distinct = 1
        for k in range(1, zeno_events):
            if _recent(rs, k) != _recent(rs, k - 1):
                distinct += 1
        if distinct >= 5:
            fst[ZENO_LIMIT] = _recent(rs, i0)
            fst[ZENO_COUNT] = zeno_events
            return True
    if have < 12:
        return False
    g_prev = _recent(rs, i10) - _recent(rs, i11)
    r = 0.0
    for k in range(9, -1, -1):
        gap = _recent(rs, k) - _recent(rs, k + 1)
        if gap <= 0.0 or g_prev <= 0.0 or gap / g_prev >= 0.995:
            return False
        r = max(r, gap / g_prev)
        g_prev = gap
    if g_prev < 1e3 * zeno_window:
        fst[ZENO_LIMIT] = _recent(rs, i0) + g_prev * r / (1 - r)
        fst[ZENO_COUNT] = 12
        return True
    return False


@njit(cache=True)
def bookkeeping(rs, max_events, max_iterations, zeno_events, zeno_window):
    """Phase 6: after a transition, the status the run stops with, or -1 to go on."""
    ist = rs[4]
    if ist[SAME] > max_iterations:
        return STUCK
    if ist[EVENTS] >= max_events:
        return MAX_EVENTS
    if zeno(rs, zeno_events, zeno_window):
        return ZENO
    return -1


@njit(cache=True)
def record_segment(pm, rs, t_stop, sensitivity, rec, counts):
    """A piece of flow ``[t, t_stop]`` in the current mode from the current state."""
    z, ist, fst = rs[0], rs[4], rs[5]
    t = fst[TIME]
    if not t_stop > t:
        return
    seg_t, seg_mode, seg_z = rec[0], rec[1], rec[2]
    m = ist[MODE]
    k = counts[0]
    seg_t[k, 0] = t
    seg_t[k, 1] = t_stop
    seg_mode[k] = m
    copy_into(seg_z[k], z)
    counts[0] = k + 1
    if sensitivity:
        copy_matrix(rs[1], propagate_mat(pm[P_PHI][m], pm[P_T][m], pm[P_H][m], rs[1], t_stop - t))


@njit(cache=True)
def run(pm, rs, restart, t0, x0, m0, t_end, sensitivity, max_events, max_iterations,
        zeno_events, zeno_window, step_budget, rec, counts):
    """Run from the state ``rs`` to ``t_end``; returns a status.

    With ``restart`` the state is first put at the start ``(t0, x0, m0)``
    (:func:`start`); otherwise the run goes on from where the state paused.

    ``rec`` = (seg_t, seg_mode, seg_z, tr_t, tr_rule, tr_imm, tr_zb, tr_za, tr_seg):
    segments ``[seg_t[k, 0], seg_t[k, 1]]`` in mode ``seg_mode[k]`` from
    ``seg_z[k]``; transitions with their time, rule, immediacy, the states around
    the reset and the number of segments before them. ``counts`` = (segments,
    transitions) written in this call; the call pauses (:data:`PAUSED`) when a
    buffer is full or a search has taken ``step_budget`` steps.
    """
    (M, H, PHI, T, L, NG, TP, TG, TD, TT, TR, CP, CR, CS, WANT, G, OMEGAS, n,
     READY, REQUIRED, STUBS) = pm
    if restart:
        start(pm, rs, t0, x0, m0)
    z, ist, fst = rs[0], rs[4], rs[5]
    N = M.shape[1]
    GM = G.shape[1]
    cap_seg = rec[0].shape[0]
    cap_tr = rec[3].shape[0]
    counts[0] = 0
    counts[1] = 0
    signs = np.zeros(GM)
    raw = np.zeros(GM)
    at_zero = np.zeros(GM, dtype=np.bool_)
    offsets = np.zeros(3 * GM)
    slopes = np.zeros(GM)
    f_guard = np.zeros(GM, dtype=np.int64)
    f_t = np.zeros(GM)
    f_dir = np.zeros(GM)
    f_z = np.zeros((GM, N))
    z_stop = np.zeros(N)
    ws = workspace(N, GM, T.shape[1])
    while True:
        if ist[PAUSE] or counts[0] >= cap_seg or counts[1] >= cap_tr:
            ist[PAUSE] = 0
            return PAUSED
        m = ist[MODE]
        if STUBS[m]:  # a combination not generated yet: the caller generates it
            return UNEXPLORED
        ng = NG[m]
        prepare_mode(pm, m)
        enter(pm, rs, signs, at_zero, raw)
        if ist[ESCAPE]:
            return ESCAPED
        fired = immediate(pm, rs, signs, at_zero) if ist[ENTERING] else -1
        ist[INITIAL] = 0
        imm = fired >= 0
        c_guard, c_dir = 0, 0.0
        if not imm:
            for i in range(ng):
                offsets[i] = dot(L[m, i], z) if at_zero[i] else 0.0
                slopes[i] = rounding_rate(M[m], L[m, i], z)[0] if at_zero[i] else 0.0
            count, t_stop, found = search(M[m], PHI[m], T[m], L[m], ng, H[m], fst[TIME], z,
                                          t_end, raw, WANT[m], offsets, slopes, step_budget,
                                          f_guard, f_t, f_dir, f_z, z_stop, ws)
            record_segment(pm, rs, t_stop, sensitivity, rec, counts)
            if found != FOUND:
                copy_into(z, z_stop)
                generator_state(OMEGAS, t_stop, z, n)
                fst[TIME] = t_stop
                if found != NONE:
                    return DIVERGED
                if t_stop >= t_end:
                    return COMPLETED
                ist[ENTERING] = 0  # the search's step budget: pause mid-mode
                ist[PAUSE] = 1
                continue
            fired, k_c = choose(pm, m, count, f_guard, f_dir, f_z)
            t_ev = f_t[0]
            if fired < 0:
                # Crossings no transition accepts: go on in this mode past them.
                copy_into(z, f_z[0])
                generator_state(OMEGAS, t_ev, z, n)
                for c in range(count):
                    if REQUIRED[m, f_guard[c], 0 if f_dir[c] > 0 else 1]:
                        fst[TIME] = t_ev
                        ist[ESCAPE] = f_guard[c] + 1
                        return INCONSISTENT
                ist[SAME] = ist[SAME] + 1 if t_ev == fst[TIME] else 0
                fst[TIME] = t_ev
                for c in range(count):
                    rs[7][f_guard[c]] = True
                    rs[8][f_guard[c]] = f_dir[c]
                ist[ENTERING] = 0
                if ist[SAME] > max_iterations:
                    return STUCK
                continue
            copy_into(z, f_z[k_c])
            generator_state(OMEGAS, t_ev, z, n)
            ist[SAME] = ist[SAME] + 1 if t_ev == fst[TIME] else 1
            fst[TIME] = t_ev
            c_guard, c_dir = f_guard[k_c], f_dir[k_c]
        if not fire(pm, rs, fired, imm, c_guard, c_dir, sensitivity, rec, counts):
            return DIVERGED
        stop = bookkeeping(rs, max_events, max_iterations, zeno_events, zeno_window)
        if stop >= 0:
            return stop
