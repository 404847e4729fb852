"""Where a guard crosses zero on the exact flow of one mode.

* :func:`entry_signs`: the effective sign of every guard when a mode is
  entered; a guard at zero (to rounding) takes the sign of its first time
  derivative clear of rounding.
* :func:`search`: the earliest crossing after ``t_a``. The flow steps on the
  grid ``t_a + k h`` with the exact propagator ``PHI = expm(M h)``; at the
  step ends the guards' ladder ``g, g', g''`` is exact. A step can hide a
  crossing only if ``g``, ``g'`` or ``g''`` changes sign on it (the step, at
  most half a radian of the fastest mode, leaves no room for a second sign
  change of ``g''``); such a step is flagged (:func:`flagged`) and examined.
* :func:`poly_roots`: inside a step the guard is its Taylor polynomial (exact
  to rounding there); it is split at the zeros of ``g''`` and ``g'`` into
  monotone pieces, and each sign change in a wanted direction is refined with
  Brent's method (:func:`brent`, scipy's ``brentq`` step for step). A touch
  within rounding of zero is a graze, not two crossings. The search takes the
  first.

The same polynomial search locates the extrema of outputs (every zero of
``y'`` on a step, see :mod:`pwsys.analysis.stats`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .flow import propagate
from .linalg import EPS, copy_into, dot, horner, horner_vec, matvec, sign, sign_or, taylor

XTOL = 1e-14  # absolute time tolerance of every root (s)
FOUND, NONE, DIVERGED = 0, 1, 2


@njit(cache=True)
def poly_value(c, d, tau, h, v_end, offset):
    """Derivative ``d`` of the polynomial (coefficients ``c[d]``) at ``tau``, minus
    ``offset`` for ``d = 0``; at the step end the exact value ``v_end[d]``."""
    if tau == h:
        v = v_end[d]
    else:
        v = horner(c[d], tau)
    return v - offset if d == 0 else v


@njit(cache=True)
def brent(c, d, a, b, h, v_end, offset, xtol, rtol):
    """Brent's method (as scipy's ``brentq``) on derivative ``d`` over ``[a, b]``."""
    xpre, xcur = a, b
    fpre = poly_value(c, d, a, h, v_end, offset)
    fcur = poly_value(c, d, b, h, v_end, offset)
    if fpre == 0.0:
        return xpre
    if fcur == 0.0:
        return xcur
    xblk, fblk, spre, scur = 0.0, 0.0, 0.0, 0.0
    for _ in range(200):
        if fpre != 0.0 and fcur != 0.0 and (fpre < 0.0) != (fcur < 0.0):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):
                spre, scur = scur, stry
            else:
                spre, scur = sbis, sbis
        else:
            spre, scur = sbis, sbis
        xpre, fpre = xcur, fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        fcur = poly_value(c, d, xcur, h, v_end, offset)
    return xcur


@njit(cache=True)
def poly_roots(c, h, v_end, offset, lo, s_start, want_up, want_down, touch, roots, dirs):
    """Sign changes of ``c[0] - offset`` on ``[lo, h]`` in the wanted directions, in
    order, into ``roots`` and ``dirs`` (as many as they hold); returns their count.

    ``c[1]``, ``c[2]`` are the coefficients of its first two derivatives and
    ``v_end`` the three exact values at ``h``; ``s_start`` is its effective sign
    at ``lo``. A root is on the post-crossing side of the polynomial. An extremum
    within ``touch`` of zero is a touch (grazing), not two crossings.
    """
    # The derivative orders as typed integers, not literals: numba would compile
    # brent and poly_value once per literal value.
    D0, D1, D2 = np.int64(0), np.int64(1), np.int64(2)
    most = roots.shape[0]
    found = 0
    ends = np.empty(3)
    ends[0] = lo
    n_ends = 1
    if poly_value(c, D2, lo, h, v_end, offset) * poly_value(c, D2, h, h, v_end, offset) < 0.0:
        ends[n_ends] = brent(c, D2, lo, h, h, v_end, offset, XTOL, 4 * EPS)
        n_ends += 1
    ends[n_ends] = h
    n_ends += 1
    # Monotone pieces: split at the zeros of the first derivative (at most one on each
    # side of the second's zero).
    cuts = np.empty(5)
    is_ext = np.zeros(5, dtype=np.bool_)
    cuts[0] = lo
    n_cuts = 1
    for p in range(n_ends - 1):
        a, b = ends[p], ends[p + 1]
        fa = poly_value(c, D1, a, h, v_end, offset)
        fb = poly_value(c, D1, b, h, v_end, offset)
        if fa * fb < 0.0:
            cuts[n_cuts] = brent(c, D1, a, b, h, v_end, offset, XTOL, 4 * EPS)
            is_ext[n_cuts] = True
            n_cuts += 1
        cuts[n_cuts] = b
        n_cuts += 1
    cs = s_start
    ga = poly_value(c, D0, lo, h, v_end, offset)
    for p in range(n_cuts - 1):
        a, b = cuts[p], cuts[p + 1]
        gb = poly_value(c, D0, b, h, v_end, offset)
        sb = sign(gb)
        if abs(gb) <= touch:
            ext = False
            for q in range(n_cuts):
                if is_ext[q] and cuts[q] == b:
                    ext = True
            if ext or abs(poly_value(c, D1, b, h, v_end, offset)) * h <= touch:
                sb = cs
        if sb != 0.0 and cs != 0.0 and sb != cs:
            if sign(ga) == -sb:
                root = brent(c, D0, a, b, h, v_end, offset, XTOL, 4 * EPS)
                step = XTOL
                for _ in range(60):
                    v = poly_value(c, D0, root, h, v_end, offset)
                    if v == 0.0 or sign(v) == sb or root >= b:
                        break
                    root = min(b, root + step)
                    step *= 2.0
            else:
                root = a
            if (sb > 0 and want_up) or (sb < 0 and want_down):
                roots[found] = root
                dirs[found] = sb
                found += 1
                if found == most:
                    return found
        if sb != 0.0:
            cs = sb
        ga = gb
    return found


@njit(cache=True)
def first_crossing(L, ng, i, z, M, h, s_start, want_up, want_down, offset, slope, z_end,
                   V, c, out_z, root1, dir1):
    """First crossing of guard ``i`` minus ``offset + slope tau`` on ``[0, h]`` from ``z``:
    ``(tau, direction)`` or ``(-1, 0)``; ``out_z`` receives the state there, already past
    the guard."""
    taylor(M, z, V)
    K = V.shape[0]
    N = z.shape[0]
    v_end = np.empty(3)
    for d in range(3):
        row = L[d * ng + i]
        for k in range(K):
            c[d, k] = dot(row, V[k])
        v_end[d] = dot(row, z_end)
    if slope != 0.0:
        c[0, 1] -= slope
        c[1, 0] -= slope
        v_end[0] -= slope * h
        v_end[1] -= slope
    absrow = 0.0
    for j in range(N):
        absrow += abs(L[i, j]) * abs(z[j])
    touch = 64 * EPS * absrow + abs(offset) * 4 * EPS
    if not poly_roots(c, h, v_end, offset, 0.0, s_start, want_up, want_down, touch, root1,
                      dir1):
        return -1.0, 0.0
    root, sb = root1[0], dir1[0]
    # The state returned must be past the guard itself, not only the polynomial.
    step = XTOL
    for _ in range(60):
        if root == h:
            for j in range(N):
                out_z[j] = z_end[j]
        elif root == 0.0:
            for j in range(N):
                out_z[j] = z[j]
        else:
            horner_vec(V, root, out_z)
        v = dot(L[i], out_z) - offset - slope * root
        if v == 0.0 or sign(v) == sb or root >= h:
            break
        root = min(h, root + step)
        step *= 2.0
    return root, sb


@njit(cache=True)
def entry_signs(M, L, ng, z, t, signs, at_zero, raw):
    """Effective sign of each guard on entry at ``z`` and which are at zero (to rounding).

    A guard at zero takes the sign of its first time derivative ``G M^k z`` clear of
    its rounding scale ``|G| |M|^k |z|`` (0: identically zero) and of what it changes
    over the uncertainty of the event time that brought the state here: a rate that
    vanishes at another guard's crossing (a breakaway at equal static and kinetic
    friction) is decided by the next derivative, where the motion goes. ``raw`` gets
    the sign clear of rounding alone: the side the guard is on for the first ~1e-14 s,
    from where the search tracks it (a dip of that length is no crossing: the search
    sees it return towards ``signs``, a direction the mode's rules do not take).
    """
    N = z.shape[0]
    d = np.empty((N + 1, ng))
    sc = np.empty((N + 1, ng))
    v = z.copy()
    va = np.abs(z)
    tmp = np.empty(N)
    for k in range(N + 1):
        for i in range(ng):
            s, a = 0.0, 0.0
            for j in range(N):
                s += L[i, j] * v[j]
                a += abs(L[i, j]) * va[j]
            d[k, i] = s
            sc[k, i] = a
        matvec(M, v, tmp)
        copy_into(v, tmp)
        for r in range(N):
            s = 0.0
            for j in range(N):
                s += abs(M[r, j]) * va[j]
            tmp[r] = s
        copy_into(va, tmp)
    dt = root_slack(t)
    for i in range(ng):
        signs[i] = 0.0
        raw[i] = 0.0
        at_zero[i] = False
        tol0 = 64 * EPS * sc[0, i] + abs(d[1, i]) * 1e-13 * max(1.0, abs(t))
        if abs(d[0, i]) > tol0:
            signs[i] = sign(d[0, i])
            raw[i] = signs[i]
            continue
        at_zero[i] = True
        for k in range(1, N + 1):
            if abs(d[k, i]) > 64 * EPS * sc[k, i]:
                raw[i] = sign(d[k, i])
                break
        for k in range(1, N + 1):
            slack = abs(d[k + 1, i]) * dt if k < N else 0.0
            if abs(d[k, i]) > 64 * EPS * sc[k, i] + slack:
                signs[i] = sign(d[k, i])
                break


@njit(cache=True)
def root_slack(t):
    """The uncertainty of an event time near ``t``: twice Brent's tolerance."""
    return 2 * (XTOL + 4 * EPS * abs(t))


@njit(cache=True)
def flagged(prev, g0, g1, d0, d1, e0, e1, h):
    """Whether a step may hide a sign change of ``g`` (its ladder ``g, g', g''`` at the
    step's ends: ``g0, g1``, ``d0, d1``, ``e0, e1``; ``prev`` its tracked sign, ``nxt``
    returned as the sign to track after the step).

    A sign change of ``g``; a turn of ``g`` (``g'`` changes sign) within reach of
    zero or with an inflection; an inflection with ``g'`` and ``g`` small.
    """
    nxt = sign(g1)
    if nxt == 0.0:
        nxt = prev
    cross = prev * nxt < 0.0
    turn = sign(d0) * sign(d1) < 0.0
    reach = (abs(g0) <= abs(d0) * h * 1.01) and (abs(g1) <= abs(d1) * h * 1.01)
    inflect = sign(e0) * sign(e1) < 0.0
    reach1 = (abs(d0) <= abs(e0) * h * 1.01) and (abs(d1) <= abs(e1) * h * 1.01)
    small = abs(g0) <= (abs(d0) + abs(e0) * h) * h * 1.01
    hit = cross or (turn and (reach or inflect)) or (inflect and reach1 and small)
    return hit, nxt


@njit(cache=True)
def workspace(N, GM, K):
    """Work arrays of the search, made once per run (not per mode visit)."""
    return (np.empty(GM), np.empty(GM), np.empty(N), np.empty(N), np.empty(N),
            np.empty((K, N)), np.empty((3, K)), np.empty(3 * GM), np.empty(3 * GM),
            np.empty(1), np.empty(1))


@njit(cache=True)
def search(M, PHI, T, L, ng, h, t_a, z_a, t_end, signs, want, offsets, slopes, step_budget,
           f_guard, f_t, f_dir, f_z, z_stop, ws):
    """Earliest crossings after ``t_a`` from ``z_a``, up to ``t_end``.

    Guard ``i`` is searched as ``g_i(t) - offsets[i] - slopes[i] (t - t_a)``: a guard at
    zero on entry is measured from there, and a rate at the rounding level there (the
    force balance of a stick phase just left, ~1e-14) is not a crossing at once.

    Returns ``(count, t_stop, status)``: ``count > 0`` crossings (simultaneous
    within the time tolerance, in ``f_*``, ``t_stop`` their time); ``count == 0``
    none up to ``t_stop``, which is ``t_end`` or, after ``step_budget`` steps, the
    step end where the search paused (``z_stop`` the state there); ``status``
    :data:`DIVERGED` if the state stops being finite.
    """
    N = z_a.shape[0]
    cur, prev, z_b, z_n, zc, Vt, coef, v_b, v_n, root1, dir1 = ws
    if ng == 0:
        # No guard: nothing to find; the flow is still stepped (budget, divergence).
        for q in range(N):
            z_b[q] = z_a[q]
        t_b = t_a
        done = 0
        while t_b < t_end:
            t_n = t_a + h * (done + 1)
            if t_n > t_end:
                propagate(PHI, T, h, z_b, t_end - t_b, z_n)
                t_n = t_end
            else:
                matvec(PHI, z_b, z_n)
            if not finite(z_n):
                copy_into(z_stop, z_b)
                return 0, t_b, DIVERGED
            t_b = t_n
            done += 1
            for q in range(N):
                z_b[q] = z_n[q]
            if done >= step_budget and t_b < t_end:
                break
        for q in range(N):
            z_stop[q] = z_b[q]
        return 0, t_b, NONE
    for i in range(ng):
        cur[i] = signs[i]
        prev[i] = signs[i]
    for q in range(N):
        z_b[q] = z_a[q]
    for q in range(3 * ng):
        v_b[q] = dot(L[q], z_b) - (offsets[q] if q < ng else 0.0)
    for i in range(ng):
        v_b[ng + i] -= slopes[i]
    for i in range(ng):
        if prev[i] == 0.0:
            prev[i] = sign(v_b[i])
    t_b = t_a
    done = 0
    while t_b < t_end:
        t_n = t_a + h * (done + 1)
        if t_n > t_end:
            propagate(PHI, T, h, z_b, t_end - t_b, z_n)
            t_n = t_end
        else:
            for r_ in range(N):
                acc = 0.0
                for c_ in range(N):
                    acc += PHI[r_, c_] * z_b[c_]
                z_n[r_] = acc
        if not finite(z_n):
            copy_into(z_stop, z_b)
            return 0, t_b, DIVERGED
        for q in range(3 * ng):
            v_n[q] = dot(L[q], z_n) - (offsets[q] if q < ng else 0.0)
        for i in range(ng):
            v_n[i] -= slopes[i] * (t_n - t_a)
            v_n[ng + i] -= slopes[i]
        hj = t_n - t_b
        count = 0
        for i in range(ng):
            s_start = cur[i] if done == 0 else sign_or(v_b[i], prev[i])
            hit, prev[i] = flagged(prev[i], v_b[i], v_n[i], v_b[ng + i], v_n[ng + i],
                                   v_b[2 * ng + i], v_n[2 * ng + i], hj)
            if not hit:
                continue
            tau, dr = first_crossing(L, ng, i, z_b, M, hj, s_start, want[i, 0], want[i, 1],
                                     offsets[i] + slopes[i] * (t_b - t_a), slopes[i], z_n,
                                     Vt, coef, zc, root1, dir1)
            if dr != 0.0:
                f_guard[count] = i
                f_t[count] = t_b + tau
                f_dir[count] = dr
                copy_into(f_z[count], zc)
                count += 1
        if count > 0:
            # Sort by time (insertion: few guards), keep those simultaneous with the first.
            for p in range(1, count):
                q = p
                while q > 0 and f_t[q] < f_t[q - 1]:
                    f_t[q], f_t[q - 1] = f_t[q - 1], f_t[q]
                    f_guard[q], f_guard[q - 1] = f_guard[q - 1], f_guard[q]
                    f_dir[q], f_dir[q - 1] = f_dir[q - 1], f_dir[q]
                    for r_ in range(N):
                        f_z[q, r_], f_z[q - 1, r_] = f_z[q - 1, r_], f_z[q, r_]
                    q -= 1
            tol = 1e-12 * max(1.0, abs(f_t[0]))
            keep = 0
            for p in range(count):
                if f_t[p] <= f_t[0] + tol:
                    keep += 1
            return keep, f_t[0], FOUND
        t_b = t_n
        done += 1
        for q in range(N):
            z_b[q] = z_n[q]
        for q in range(3 * ng):
            v_b[q] = v_n[q]
        if done >= step_budget and t_b < t_end:
            break
    for q in range(N):
        z_stop[q] = z_b[q]
    return 0, t_b, NONE


@njit(cache=True)
def finite(z):
    for q in range(z.shape[0]):
        if not np.isfinite(z[q]):
            return False
    return True
