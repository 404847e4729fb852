"""The compiled (numba) kernel: the period map of a packed model and its orbit metrics.

The same event semantics as :mod:`pwsys.core.engine` and :mod:`pwsys.core.events`
(entry signs, immediate transitions, the surface just crossed, grazing stops,
crossings no rule accepts, saltation matrices), on plain arrays so that numba
compiles it once per machine (``cache=True``: the machine code is kept on disk).

Numerics. The search steps with cached exact powers of ``expm(M h)``. Inside a
step (``tau <= h``) the flow is its Taylor series ``z(tau) = sum_k v_k tau^k``,
``v_k = M^k z / k!``: the step bound keeps the (balanced) ``|M| h`` small, so
:data:`TAYLOR` terms are exact to rounding, and a guard on the step is a
polynomial whose value and derivatives cost a Horner pass. Roots are found with
Brent's method on that polynomial to the engine's time tolerance.

Statuses: :data:`OK`, or :data:`FALLBACK` when the run meets something the
kernel leaves to the reference engine (an event loop, Zeno accumulation, a
diverging flow, a full transition buffer); the caller then runs the numpy path.
"""

from __future__ import annotations

import numpy as np
from numba import njit

OK, FALLBACK = 0, 1
EPS = np.finfo(np.float64).eps
XTOL = 1e-14
TAYLOR = 30  # most series terms within one step (fewer where the step allows)
# The metrics' quadrature: 10 Gauss-Legendre nodes on steps of two search steps (one
# radian of the fastest mode). Squares of quadratic signals reach four times that rate:
# the rule's error bound there is ~1e-18 of the integrand, i.e. exact to rounding.
GAUSS_X, GAUSS_W = np.polynomial.legendre.leggauss(10)
METRIC_STEPS = 2  # search steps per metrics step


# ----------------------------------------------------------------- small algebra
@njit(cache=True)
def _matvec(A, x, out):
    # Column by column: the row sums are independent chains (no serial reduction).
    n, m = A.shape
    for i in range(n):
        out[i] = 0.0
    for j in range(m):
        xj = x[j]
        if xj != 0.0:
            for i in range(n):
                out[i] += A[i, j] * xj


@njit(cache=True)
def _dot(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(cache=True)
def _matmul(A, B):
    n, k = A.shape
    m = B.shape[1]
    C = np.zeros((n, m))
    for i in range(n):
        for p in range(k):
            a = A[i, p]
            if a != 0.0:
                for j in range(m):
                    C[i, j] += a * B[p, j]
    return C


@njit(cache=True)
def _taylor(M, z, V):
    """``V[k] = M^k z / k!`` for ``k < TAYLOR``."""
    N = z.shape[0]
    for i in range(N):
        V[0, i] = z[i]
    for k in range(1, V.shape[0]):
        for i in range(N):
            V[k, i] = 0.0
        for j in range(N):
            vj = V[k - 1, j] / k
            if vj != 0.0:
                for i in range(N):
                    V[k, i] += M[i, j] * vj


@njit(cache=True)
def _horner_vec(V, tau, out):
    K, N = V.shape
    for i in range(N):
        out[i] = V[K - 1, i]
    for k in range(K - 2, -1, -1):
        for i in range(N):
            out[i] = out[i] * tau + V[k, i]


@njit(cache=True)
def _horner(c, tau):
    s = c[c.shape[0] - 1]
    for k in range(c.shape[0] - 2, -1, -1):
        s = s * tau + c[k]
    return s


@njit(cache=True)
def _expm_taylor(T, tau):
    """``expm(M tau) = sum_k T_k tau^k`` (``T_k = M^k / k!``), for ``tau <= h``."""
    E = np.empty(T.shape[1:])
    _expm_taylor_into(T, tau, E)
    return E


@njit(cache=True)
def _sign(v):
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@njit(cache=True)
def _sign_or(v, fallback):
    return _sign(v) if v != 0.0 else fallback


@njit(cache=True)
def _gen_state(omegas, t, z, n):
    """Reset the generator part of ``z`` to its exact value at ``t``."""
    z[n] = 1.0
    for k in range(omegas.shape[0]):
        ph = omegas[k] * t
        z[n + 1 + 2 * k] = np.sin(ph)
        z[n + 2 + 2 * k] = np.cos(ph)


# ------------------------------------------------------------------ root finding
@njit(cache=True)
def _poly_val(c, d, tau, h, v_end, offset):
    """Guard derivative ``d`` (coefficients ``c[d]``) at ``tau``; the step end is ``v_end``."""
    if tau == h:
        v = v_end[d]
    else:
        v = _horner(c[d], tau)
    return v - offset if d == 0 else v


@njit(cache=True)
def _brent(c, d, a, b, h, v_end, offset, xtol, rtol):
    """Brent's method (as scipy's ``brentq``) on guard derivative ``d`` over ``[a, b]``."""
    xpre, xcur = a, b
    fpre = _poly_val(c, d, a, h, v_end, offset)
    fcur = _poly_val(c, d, b, h, v_end, offset)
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
        fcur = _poly_val(c, d, xcur, h, v_end, offset)
    return xcur


@njit(cache=True)
def _first_crossing(L, ng, i, z, M, h, s_start, want_up, want_down, offset, z_end,
                    V, c, out_z):
    """First crossing of guard ``i`` on ``[0, h]`` from ``z``: (offset tau, direction) or (-1, 0).

    Mirrors ``events._first_crossing``: split at the zeros of ``g''`` and ``g'``
    so that ``g`` is monotone on each piece; a touch within rounding of zero is
    no crossing; the root is taken on the post-crossing side.
    """
    _taylor(M, z, V)
    K = V.shape[0]
    N = z.shape[0]
    v_end = np.empty(3)
    for d in range(3):
        row = L[d * ng + i]
        for k in range(K):
            c[d, k] = _dot(row, V[k])
        v_end[d] = _dot(row, z_end)
    ends = np.empty(3)
    ends[0] = 0.0
    n_ends = 1
    f2a = _poly_val(c, 2, 0.0, h, v_end, offset)
    f2b = _poly_val(c, 2, h, h, v_end, offset)
    if f2a * f2b < 0.0:
        ends[n_ends] = _brent(c, 2, 0.0, h, h, v_end, offset, XTOL, 4 * EPS)
        n_ends += 1
    ends[n_ends] = h
    n_ends += 1
    cuts = np.empty(4)
    is_ext = np.zeros(4, dtype=np.bool_)
    cuts[0] = 0.0
    n_cuts = 1
    for p in range(n_ends - 1):
        a, b = ends[p], ends[p + 1]
        fa = _poly_val(c, 1, a, h, v_end, offset)
        fb = _poly_val(c, 1, b, h, v_end, offset)
        if fa * fb < 0.0:
            cuts[n_cuts] = _brent(c, 1, a, b, h, v_end, offset, XTOL, 4 * EPS)
            is_ext[n_cuts] = True
            n_cuts += 1
        cuts[n_cuts] = b
        n_cuts += 1
    absrow = 0.0
    for j in range(N):
        absrow += abs(L[i, j]) * abs(z[j])
    touch = 64 * EPS * absrow + abs(offset) * 4 * EPS
    cs = s_start
    ga = _poly_val(c, 0, 0.0, h, v_end, offset)
    for p in range(n_cuts - 1):
        a, b = cuts[p], cuts[p + 1]
        gb = _poly_val(c, 0, b, h, v_end, offset)
        sb = _sign(gb)
        if abs(gb) <= touch:
            ext = False
            for q in range(n_cuts):
                if is_ext[q] and cuts[q] == b:
                    ext = True
            if ext or abs(_poly_val(c, 1, b, h, v_end, offset)) * h <= touch:
                sb = cs
        if sb != 0.0 and cs != 0.0 and sb != cs:
            if _sign(ga) == -sb:
                root = _brent(c, 0, a, b, h, v_end, offset, XTOL, 4 * EPS)
                step = XTOL
                for _ in range(60):
                    v = _poly_val(c, 0, root, h, v_end, offset)
                    if v == 0.0 or _sign(v) == sb or root >= b:
                        break
                    root = min(b, root + step)
                    step *= 2.0
            else:
                root = a
            if (sb > 0 and want_up) or (sb < 0 and want_down):
                # The state returned must be past the guard itself (not only the polynomial).
                step = XTOL
                for _ in range(60):
                    if root == h:
                        for j in range(N):
                            out_z[j] = z_end[j]
                    elif root == 0.0:
                        for j in range(N):
                            out_z[j] = z[j]
                    else:
                        _horner_vec(V, root, out_z)
                    v = _dot(L[i], out_z) - offset
                    if v == 0.0 or _sign(v) == sb or root >= b:
                        break
                    root = min(b, root + step)
                    step *= 2.0
                return root, sb
        if sb != 0.0:
            cs = sb
        ga = gb
    return -1.0, 0.0


# ------------------------------------------------------------------------ search
@njit(cache=True)
def _entry_signs(M, L, ng, z, t, signs, at_zero):
    """Effective sign of each guard on entry at ``z`` (as ``events.entry_signs``)."""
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
        _matvec(M, v, tmp)
        v[:] = tmp
        for r in range(N):
            s = 0.0
            for j in range(N):
                s += abs(M[r, j]) * va[j]
            tmp[r] = s
        va[:] = tmp
    for i in range(ng):
        signs[i] = 0.0
        at_zero[i] = False
        tol0 = 64 * EPS * sc[0, i] + abs(d[1, i]) * 1e-13 * max(1.0, abs(t))
        if abs(d[0, i]) > tol0:
            signs[i] = _sign(d[0, i])
            continue
        at_zero[i] = True
        for k in range(1, N + 1):
            if abs(d[k, i]) > 64 * EPS * sc[k, i]:
                signs[i] = _sign(d[k, i])
                break


@njit(cache=True)
def _propagate(PHI, T, h, z, tau, out):
    """``expm(M tau) z``: whole steps with ``PHI = expm(M h)``, then the Taylor remainder."""
    N = z.shape[0]
    k = int(np.floor(tau / h))
    r = tau - k * h
    if r < 0.0:
        k -= 1
        r += h
    w = z.copy()
    tmp = np.empty(N)
    for _ in range(k):
        _matvec(PHI, w, tmp)
        w[:] = tmp
    if r > 0.0:
        E = _expm_taylor(T, r)
        _matvec(E, w, out)
    else:
        out[:] = w


@njit(cache=True)
def _propagate_mat(PHI, T, h, J, tau):
    """``expm(M tau) J`` (the sensitivity along a segment): ``PHI^k`` by repeated squaring."""
    k = int(np.floor(tau / h))
    r = tau - k * h
    if r < 0.0:
        k -= 1
        r += h
    if r > 0.0:
        J = _matmul(_expm_taylor(T, r), J)
    base = PHI.copy()
    while k > 0:
        if k & 1:
            J = _matmul(base, J)
        k >>= 1
        if k:
            base = _matmul(base, base)
    return J


@njit(cache=True)
def _expm_taylor_into(T, tau, E):
    """``E = expm(M tau) = sum_k T_k tau^k`` in place (no allocation), for ``tau <= h``."""
    K, N, _ = T.shape
    for i in range(N):
        for j in range(N):
            E[i, j] = T[K - 1, i, j]
    for k in range(K - 2, -1, -1):
        for i in range(N):
            for j in range(N):
                E[i, j] = E[i, j] * tau + T[k, i, j]


@njit(cache=True)
def _prepare_mode(M, H, T, PHI, NODES, READY, m):
    """Mode ``m``'s step data, made on its first visit (a sweep point pays only for the
    modes its orbit uses): ``T_k = M^k / k!``, ``PHI = expm(M h)`` and the exponentials at
    the quadrature nodes of a whole step (``NODES[q]``)."""
    if READY[m]:
        return
    Mm = M[m]
    Tm = T[m]
    K, N, _ = Tm.shape
    for i in range(N):
        for j in range(N):
            Tm[0, i, j] = 1.0 if i == j else 0.0
    for k in range(1, K):
        inv = 1.0 / k
        for i in range(N):
            for j in range(N):
                Tm[k, i, j] = 0.0
            for p in range(N):
                a = Mm[i, p] * inv
                if a != 0.0:
                    for j in range(N):
                        Tm[k, i, j] += a * Tm[k - 1, p, j]
    h = H[m]
    _expm_taylor_into(Tm, h, PHI[m])
    # Nodes of a metrics step (2 h): the series holds up to h, beyond it E(tau/2)^2.
    nq = GAUSS_X.shape[0]
    half = np.empty((N, N))
    for q in range(nq + 1):
        tau = h * (1.0 + GAUSS_X[q]) if q < nq else 2.0 * h
        if tau <= h:
            _expm_taylor_into(Tm, tau, NODES[m, q])
        else:
            _expm_taylor_into(Tm, 0.5 * tau, half)
            for i in range(N):
                for j in range(N):
                    acc = 0.0
                    for p in range(N):
                        acc += half[i, p] * half[p, j]
                    NODES[m, q, i, j] = acc
    READY[m] = True


@njit(cache=True)
def setup(M, G, n_guards):
    """Per-parameter-set data: guard ladders ``G, G M, G M^2`` and balanced norms of the
    modes."""
    nm, N, _ = M.shape
    gm = G.shape[1]
    L = np.zeros((nm, 3 * gm, N))
    beta = np.empty(nm)
    for m in range(nm):
        g = n_guards[m]
        for i in range(g):
            for j in range(N):
                L[m, i, j] = G[m, i, j]
            for j in range(N):
                s = 0.0
                for k in range(N):
                    s += G[m, i, k] * M[m, k, j]
                L[m, g + i, j] = s
            for j in range(N):
                s = 0.0
                for k in range(N):
                    s += L[m, g + i, k] * M[m, k, j]
                L[m, 2 * g + i, j] = s
        beta[m] = balanced_norm(M[m])
    return L, beta


@njit(cache=True)
def balanced_norm(M):
    """1-norm of ``M`` after diagonal (power-of-two) balancing, Osborne's iteration."""
    N = M.shape[0]
    d = np.ones(N)
    for _ in range(20):
        changed = False
        for i in range(N):
            c, r = 0.0, 0.0
            for j in range(N):
                if j != i:
                    c += abs(M[j, i]) * d[i] / d[j]  # column i of D^-1 M D
                    r += abs(M[i, j]) * d[j] / d[i]  # row i
            if c == 0.0 or r == 0.0:
                continue
            f = 1.0
            while c * f * f < r / 2.0:
                f *= 2.0
            while c * f * f > 2.0 * r:
                f /= 2.0
            if f != 1.0:
                d[i] *= f  # column i grows by f, row i shrinks by f
                changed = True
        if not changed:
            break
    best = 0.0
    for j in range(N):
        s = 0.0
        for i in range(N):
            s += abs(M[i, j]) * d[j] / d[i]
        best = max(best, s)
    return best


@njit(cache=True)
def _workspace(N, GM, K):
    """Work arrays of the search, made once per run (not per mode visit)."""
    return (np.empty(GM), np.empty(GM), np.empty(N), np.empty(N), np.empty(N),
            np.empty((K, N)), np.empty((3, K)), np.empty(3 * GM), np.empty(3 * GM))


@njit(cache=True)
def _search(M, P, T, L, ng, h, t_a, z_a, t_end, signs, want, offsets,
            f_guard, f_t, f_dir, f_z, z_final, ws):
    """Earliest crossings after ``t_a``: (count, status); count 0 means none up to ``t_end``.

    Step by step on the grid ``t_a + k h`` (the last step ends at ``t_end``):
    the guards' ladder ``g, g', g''`` at both ends of a step flags a step that
    may hide a crossing (the rule of ``events._flag_steps``: a sign change, a
    turn of ``g`` within reach of zero, an inflection), and the search stops
    at the first step with one. Found crossings (simultaneous within the time tolerance) are in
    ``f_*``; with none, ``z_final`` is the state at ``t_end``.
    """
    N = z_a.shape[0]
    if ng == 0:
        _propagate(P, T, h, z_a, t_end - t_a, z_final)
        return 0, OK
    cur, prev, z_b, z_n, zc, Vt, coef, v_b, v_n = ws
    for i in range(ng):
        cur[i] = signs[i]
        prev[i] = signs[i]
    for q in range(N):
        z_b[q] = z_a[q]
    for q in range(3 * ng):
        v_b[q] = _dot(L[q], z_b) - (offsets[q] if q < ng else 0.0)
    for i in range(ng):
        if prev[i] == 0.0:
            prev[i] = _sign(v_b[i])
    t_b = t_a
    done = 0
    while t_b < t_end:
        t_n = t_a + h * (done + 1)
        if t_n > t_end:
            _propagate(P, T, h, z_b, t_end - t_b, z_n)
            t_n = t_end
        else:
            for r_ in range(N):
                acc = 0.0
                for c_ in range(N):
                    acc += P[r_, c_] * z_b[c_]
                z_n[r_] = acc
        for q in range(N):
            if not np.isfinite(z_n[q]):
                return 0, FALLBACK
        for q in range(3 * ng):
            v_n[q] = _dot(L[q], z_n) - (offsets[q] if q < ng else 0.0)
        hj = t_n - t_b
        count = 0
        for i in range(ng):
            g0, g1 = v_b[i], v_n[i]
            d0, d1 = v_b[ng + i], v_n[ng + i]
            e0, e1 = v_b[2 * ng + i], v_n[2 * ng + i]
            nxt = _sign(g1)
            if nxt == 0.0:
                nxt = prev[i]
            cross = prev[i] * nxt < 0.0
            s_start = cur[i] if done == 0 else _sign_or(g0, prev[i])
            prev[i] = nxt
            turn = _sign(d0) * _sign(d1) < 0.0
            reach = (abs(g0) <= abs(d0) * hj * 1.01) and (abs(g1) <= abs(d1) * hj * 1.01)
            inflect = _sign(e0) * _sign(e1) < 0.0
            reach1 = (abs(d0) <= abs(e0) * hj * 1.01) and (abs(d1) <= abs(e1) * hj * 1.01)
            small = abs(g0) <= (abs(d0) + abs(e0) * hj) * hj * 1.01
            if not (cross or (turn and (reach or inflect)) or (inflect and reach1 and small)):
                continue
            tau, dr = _first_crossing(L, ng, i, z_b, M, hj, s_start, want[i, 0], want[i, 1],
                                      offsets[i], z_n, Vt, coef, zc)
            if dr != 0.0:
                f_guard[count] = i
                f_t[count] = t_b + tau
                f_dir[count] = dr
                f_z[count] = zc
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
            return keep, OK
        t_b = t_n
        done += 1
        for q in range(N):
            z_b[q] = z_n[q]
        for q in range(3 * ng):
            v_b[q] = v_n[q]
    _propagate(P, T, h, z_a, t_end - t_a, z_final)
    return 0, OK


# ---------------------------------------------------------------- the period map
@njit(cache=True)
def _cond_ok(r, z, c_ptr, c_rows, c_strict):
    for q in range(c_ptr[r], c_ptr[r + 1]):
        v = _dot(c_rows[q], z)
        if c_strict[q]:
            if not v > 0.0:
                return False
        elif not v >= 0.0:
            return False
    return True


@njit(cache=True)
def run(pm, t0, t_end, x0, m0, sensitivity, max_iterations, zeno_window,
        z_out, J_out, seg_t, seg_mode, seg_z, tr_t, tr_rule, tr_imm, tr_zb, tr_za, counts):
    """Simulate from ``(t0, x0, m0)`` to ``t_end``; returns a status.

    ``counts`` receives (final mode, segments, transitions). Segments are
    ``[seg_t[k, 0], seg_t[k, 1]]`` in mode ``seg_mode[k]`` from ``seg_z[k]``;
    transitions record time, rule, immediacy and the states around the reset.
    """
    (M, H, PHI, T, L, NG, TP, TG, TD, TT, TR, CP, CR, CS, WANT, G, OMEGAS, n, NODES,
     READY) = pm
    N = M.shape[1]
    GM = G.shape[1]
    cap_seg = seg_t.shape[0]
    cap_tr = tr_t.shape[0]
    z = np.empty(N)
    z[:n] = x0
    _gen_state(OMEGAS, t0, z, n)
    t = t0
    m = m0
    J = np.eye(N)[:, :n].copy()  # d z / d x0: the generator's start is not a variable
    n_seg = 0
    n_tr = 0
    same_instant = 0
    entering = True
    initial = True
    have_crossed = False
    crossed_row = np.zeros(N)
    crossed_dir = 0.0
    have_back = False
    back_mode, back_t, back_dir = -1, 0.0, 0.0
    back_row = np.zeros(N)
    c_guard, c_dir = 0, 0.0
    ov = np.zeros(GM, dtype=np.bool_)
    ov_sign = np.zeros(GM)
    have_salt = False
    salt_t = 0.0
    J0 = J.copy()
    R_acc = np.eye(N)
    f_minus = np.zeros(N)
    salt_g = np.zeros(N)
    salt_rate = 0.0
    signs = np.zeros(GM)
    at_zero = np.zeros(GM, dtype=np.bool_)
    offsets = np.zeros(3 * GM)
    f_guard = np.zeros(GM, dtype=np.int64)
    f_t = np.zeros(GM)
    f_dir = np.zeros(GM)
    f_z = np.zeros((GM, N))
    z_final = np.zeros(N)
    tmp = np.zeros(N)
    fm = np.zeros(N)
    ws = _workspace(N, GM, T.shape[1])
    while True:
        ng = NG[m]
        Mm = M[m]
        _prepare_mode(M, H, T, PHI, NODES, READY, m)
        _entry_signs(Mm, L[m], ng, z, t, signs, at_zero)
        for i in range(ng):
            if ov[i]:
                signs[i] = ov_sign[i]
                at_zero[i] = False
            ov[i] = False
        if have_crossed:
            # The surface just crossed is past in the new mode (parallel rows).
            nr = np.sqrt(_dot(crossed_row, crossed_row))
            for i in range(ng):
                if not at_zero[i]:
                    continue
                dt_ = _dot(G[m, i], crossed_row)
                ng_ = np.sqrt(_dot(G[m, i], G[m, i]))
                if abs(dt_) >= (1 - 1e-12) * nr * ng_ and dt_ != 0.0:
                    signs[i] = crossed_dir * _sign(dt_)
                    at_zero[i] = False
            have_crossed = False
        fired = -1
        if entering:
            for r in range(TP[m], TP[m + 1]):
                i = TG[r]
                beyond = initial and TD[r] != 0
                if not (at_zero[i] or beyond) or signs[i] == 0.0:
                    continue
                if TD[r] != 0 and TD[r] != signs[i]:
                    continue
                if CP[r + 1] > CP[r] and not _cond_ok(r, z, CP, CR, CS):
                    continue
                fired = r
                break
        initial = False
        imm = fired >= 0
        if not imm:
            for i in range(ng):
                offsets[i] = _dot(L[m, i], z) if at_zero[i] else 0.0
            for q in range(ng, 3 * ng):
                offsets[q] = 0.0
            count, st = _search(Mm, PHI[m], T[m], L[m], ng, H[m], t, z, t_end, signs, WANT[m],
                                offsets, f_guard, f_t, f_dir, f_z, z_final, ws)
            if st != OK:
                return FALLBACK
            t_stop = t_end if count == 0 else f_t[0]
            if t_stop > t:
                if n_seg >= cap_seg:
                    return FALLBACK
                seg_t[n_seg, 0] = t
                seg_t[n_seg, 1] = t_stop
                seg_mode[n_seg] = m
                seg_z[n_seg] = z
                n_seg += 1
                if sensitivity:
                    J = _propagate_mat(PHI[m], T[m], H[m], J, t_stop - t)
            if count == 0:
                z[:] = z_final
                _gen_state(OMEGAS, t_end, z, n)
                t = t_end
                for q in range(N):
                    if not np.isfinite(z[q]):
                        return FALLBACK
                break
            # The transition that fires, by priority, among simultaneous crossings.
            fired, k_c = -1, -1
            for r in range(TP[m], TP[m + 1]):
                for c in range(count):
                    if f_guard[c] != TG[r]:
                        continue
                    if TD[r] != 0 and TD[r] != f_dir[c]:
                        break
                    if CP[r + 1] > CP[r] and not _cond_ok(r, f_z[c], CP, CR, CS):
                        break
                    fired, k_c = r, c
                    break
                if fired >= 0:
                    break
            t_ev = f_t[0]
            if fired < 0:
                # Crossings no transition accepts: go on in this mode past them.
                z[:] = f_z[0]
                _gen_state(OMEGAS, t_ev, z, n)
                same_instant = same_instant + 1 if t_ev == t else 0
                t = t_ev
                for c in range(count):
                    ov[f_guard[c]] = True
                    ov_sign[f_guard[c]] = f_dir[c]
                entering = False
                if same_instant > max_iterations:
                    return FALLBACK
                continue
            z[:] = f_z[k_c]
            _gen_state(OMEGAS, t_ev, z, n)
            same_instant = same_instant + 1 if t_ev == t else 1
            t = t_ev
            c_guard, c_dir = f_guard[k_c], f_dir[k_c]
        # Fire rule `fired` at t from z.
        src = m
        dst = TT[fired]
        _matvec(TR[fired], z, tmp)
        z_new = tmp.copy()
        _gen_state(OMEGAS, t, z_new, n)
        for q in range(N):
            if not np.isfinite(z_new[q]):
                return FALLBACK
        if sensitivity:
            R = TR[fired]
            if imm and have_salt and salt_t == t:
                R_acc = _matmul(R, R_acc)
                S = R_acc.copy()
                if salt_rate != 0.0:
                    _matvec(M[dst], z_new, fm)
                    _matvec(R_acc, f_minus, tmp)
                    for a in range(N):
                        for b in range(N):
                            S[a, b] += (fm[a] - tmp[a]) * salt_g[b] / salt_rate
                J = _matmul(S, J0)
            else:
                S = R.copy()
                have_salt = False
                if not imm:
                    salt_g[:] = G[src, TG[fired]]
                    _matvec(M[src], z, f_minus)
                    salt_rate = _dot(salt_g, f_minus)
                    if salt_rate != 0.0:
                        _matvec(M[dst], z_new, fm)
                        _matvec(R, f_minus, tmp)
                        for a in range(N):
                            for b in range(N):
                                S[a, b] += (fm[a] - tmp[a]) * salt_g[b] / salt_rate
                    have_salt = True
                    salt_t = t
                    J0 = J.copy()
                    R_acc = R.copy()
                J = _matmul(S, J)
        if n_tr >= cap_tr:
            return FALLBACK
        tr_t[n_tr] = t
        tr_rule[n_tr] = fired
        tr_imm[n_tr] = imm
        tr_zb[n_tr] = z
        tr_za[n_tr] = z_new
        n_tr += 1
        z[:] = z_new
        if imm:
            if have_back and back_mode == dst and back_t == t:
                # Straight back into the mode just left (a grazing stop): its crossing is past.
                have_crossed = True
                crossed_row[:] = back_row
                crossed_dir = back_dir
            have_back = False
            same_instant += 1
        else:
            have_crossed = True
            crossed_row[:] = G[src, c_guard]
            crossed_dir = c_dir
            have_back = True
            back_mode, back_t = src, t
            back_row[:] = crossed_row
            back_dir = c_dir
        m = dst
        entering = True
        if same_instant > max_iterations:
            return FALLBACK
        # Zeno: many transitions at distinct times within the window, or shrinking gaps.
        if n_tr >= 20 and tr_t[n_tr - 1] - tr_t[n_tr - 20] <= zeno_window:
            return FALLBACK
        if n_tr >= 12:
            shrinking = True
            g_prev = tr_t[n_tr - 11] - tr_t[n_tr - 12]
            for q in range(n_tr - 10, n_tr):
                gap = tr_t[q] - tr_t[q - 1]
                if gap <= 0.0 or g_prev <= 0.0 or gap / g_prev >= 0.995:
                    shrinking = False
                    break
                g_prev = gap
            if shrinking and g_prev < 1e-6 * max(1.0, t_end - tr_t[0]):
                return FALLBACK
    z_out[:] = z
    if sensitivity:
        J_out[:, :] = J
    counts[0] = m
    counts[1] = n_seg
    counts[2] = n_tr
    return OK


# ------------------------------------------------------------------ orbit metrics
@njit(cache=True)
def _keep(vals, where, zkeep, i, side, y, seg, d_lo, d_hi, t_node, z, sgn):
    """Keep the three best local extrema of the samples of signal ``i`` (``side`` 0: maxima,
    1: minima), with the state there; ``where`` holds (segment, the polish interval
    ``[d_lo, d_hi]`` about the sample, sample time)."""
    worst = 0
    for c in range(1, 3):
        if sgn * (vals[i, side, worst] - vals[i, side, c]) > 0.0:
            worst = c
    if not sgn * (y - vals[i, side, worst]) > 0.0:
        return
    vals[i, side, worst] = y
    where[i, side, worst, 0] = seg
    where[i, side, worst, 1] = d_lo
    where[i, side, worst, 2] = d_hi
    where[i, side, worst, 3] = t_node
    for c in range(z.shape[0]):
        zkeep[i, side, worst, c] = z[c]


@njit(cache=True)
def _signal_poly(kind, row, Q, C, i, n, p, QC):
    """Taylor coefficients ``p`` of signal ``i`` about a point whose state series is ``C``
    (``z(dt) = sum_k C[k] dt^k``): a state, an affine row, or ``z^T Q z`` (a Cauchy
    product of the series)."""
    KL = C.shape[0]
    if i < n:
        for k in range(KL):
            p[k] = C[k, i]
    elif kind == 0:
        for k in range(KL):
            p[k] = _dot(row, C[k])
    else:
        for k in range(KL):
            _matvec(Q, C[k], QC[k])
        for k in range(KL):
            acc = 0.0
            for a in range(k + 1):
                acc += _dot(C[a], QC[k - a])
            p[k] = acc


@njit(cache=True)
def _poly3(p, x):
    """Value, first and second derivative of ``sum_k p[k] x^k`` (one Horner pass)."""
    K = p.shape[0]
    v, d1, d2 = p[K - 1], 0.0, 0.0
    for k in range(K - 2, -1, -1):
        d2 = d2 * x + d1
        d1 = d1 * x + v
        v = v * x + p[k]
    return v, d1, 2.0 * d2


@njit(cache=True)
def metrics(pm, sig, t_lo, t_hi, seg_t, seg_mode, seg_z, n_seg):
    """Max, min, time integral and integral of the square of every signal over ``[t_lo, t_hi]``.

    ``sig`` holds per mode and signal the kind (0 affine row, 1 quadratic
    form), the rows ``H`` and forms ``Q``, the series length of the polish and
    the signals as sparse terms. Integrals: 10-point Gauss-Legendre on steps of
    two search steps (band-limited integrands on steps of at most one radian
    of the fastest mode, four for the square of a quadratic signal: exact to
    rounding). Extrema: samples at the nodes and both ends of
    every step (left limits at events count). A local extremum of a signal's
    sample sequence within a segment is a candidate (the signal's own
    extremum lies between the neighbouring samples); the three best of each
    signal are polished by Newton on ``y' = 0`` on the signal's Taylor
    polynomial about that sample, between its neighbours (at most a fifth of
    a step away: the series is exact to rounding there). Returns an array of
    shape (4, n_sig).
    """
    (M, H, PHI, T, L, NG, TP, TG, TD, TT, TR, CP, CR, CS, WANT, G, OMEGAS, n, NODES,
     READY) = pm
    (KIND, HR, QF, KL, SP, SA, SB, SC) = sig
    N = M.shape[1]
    n_sig = KIND.shape[1]
    nq = GAUSS_X.shape[0]
    ns = nq + 2  # samples per step: the nodes, then the step's start and end
    out = np.zeros((4, n_sig))
    vals = np.empty((n_sig, 2, 3))
    vals[:, 0, :] = -np.inf
    vals[:, 1, :] = np.inf
    where = np.full((n_sig, 2, 3, 4), -1.0)
    zkeep = np.zeros((n_sig, 2, 3, N))  # state at each candidate's sample
    out[0, :] = -np.inf
    out[1, :] = np.inf
    # The last two samples of each signal in the current segment (value, time; the last
    # one's place in ZN) and how many there are.
    p1_v = np.zeros(n_sig)
    p1_t = np.zeros(n_sig)
    p1_q = np.zeros(n_sig, dtype=np.int64)
    p2_v = np.zeros(n_sig)
    p2_t = np.zeros(n_sig)
    n_prev = np.zeros(n_sig, dtype=np.int64)
    thr_hi = np.full(n_sig, -np.inf)  # the worst of the three kept (a sample must beat it)
    thr_lo = np.full(n_sig, np.inf)
    V = np.empty((T.shape[1], N))
    V2 = np.empty((T.shape[1], N))
    z_mid = np.empty(N)
    z = np.empty(N)
    ZT = np.empty((N, ns))
    Y = np.empty(ns)
    tq = np.empty(ns)
    wq = np.empty(ns)
    for s in range(n_seg):
        a = max(seg_t[s, 0], t_lo)
        b = min(seg_t[s, 1], t_hi)
        if b <= a:
            continue
        m = seg_mode[s]
        _prepare_mode(M, H, T, PHI, NODES, READY, m)
        h_s = H[m]  # the search step: the Taylor series is exact up to it
        h = METRIC_STEPS * h_s
        _propagate(PHI[m], T[m], h_s, seg_z[s], a - seg_t[s, 0], z)
        _gen_state(OMEGAS, a, z, n)
        tau_total = b - a
        k_steps = max(1, int(np.ceil(tau_total / h - 1e-12)))
        for k in range(k_steps):
            s0 = k * h
            length = min(h, tau_total - s0)
            if length <= 0.0:
                break
            for q in range(nq):
                tq[q] = 0.5 * length * (1.0 + GAUSS_X[q])
                wq[q] = 0.5 * length * GAUSS_W[q]
            tq[nq] = 0.0
            tq[nq + 1] = length
            # States at the samples, by columns (ZT[:, q]): the signal sums below run
            # over contiguous samples.
            if length == h:
                for q in range(nq):
                    for r_ in range(N):
                        acc = 0.0
                        for c_ in range(N):
                            acc += NODES[m, q, r_, c_] * z[c_]
                        ZT[r_, q] = acc
                for r_ in range(N):
                    acc = 0.0
                    for c_ in range(N):
                        acc += NODES[m, nq, r_, c_] * z[c_]
                    ZT[r_, nq + 1] = acc
            else:
                # A shorter step: the series about its start up to h_s, then about z(h_s).
                _taylor(M[m], z, V)
                second = False
                for q in range(ns):
                    if q == nq:
                        continue
                    tau = tq[q]
                    W = V
                    if tau > h_s:
                        if not second:
                            _horner_vec(V, h_s, z_mid)
                            _taylor(M[m], z_mid, V2)
                            second = True
                        W = V2
                        tau -= h_s
                    for r_ in range(N):
                        acc = W[W.shape[0] - 1, r_]
                        for k_ in range(W.shape[0] - 2, -1, -1):
                            acc = acc * tau + W[k_, r_]
                        ZT[r_, q] = acc
            for c_ in range(N):
                ZT[c_, nq] = z[c_]
            first = k == 0  # the start of a later step is the end of the last
            t_step = a + s0
            for i in range(n_sig):
                # y = sum of c z[a] z[b] over the signal's terms, all samples at once.
                for q in range(ns):
                    Y[q] = 0.0
                for t_ in range(SP[m, i], SP[m, i + 1]):
                    ia, ib, ct = SA[t_], SB[t_], SC[t_]
                    for q in range(ns):
                        Y[q] += ct * ZT[ia, q] * ZT[ib, q]
                i1, i2 = 0.0, 0.0
                for q in range(nq):
                    wy = wq[q] * Y[q]
                    i1 += wy
                    i2 += wy * Y[q]
                out[2, i] += i1
                out[3, i] += i2
                # The samples in time order: a local extremum of the sequence is a candidate
                # (the signal's extremum lies between its neighbours).
                if p1_q[i] == nq + 1:
                    p1_q[i] = nq  # the last step's end is this step's start
                for o in range(ns):
                    if o == 0:
                        if not first:
                            continue
                        q = nq
                    elif o <= nq:
                        q = o - 1
                    else:
                        q = nq + 1
                    y = Y[q]
                    ty = t_step + tq[q]
                    if y > out[0, i]:
                        out[0, i] = y
                    if y < out[1, i]:
                        out[1, i] = y
                    if n_prev[i] >= 1:
                        pv = p1_v[i]
                        lo_ = p2_t[i] - p1_t[i] if n_prev[i] >= 2 else 0.0
                        if (n_prev[i] < 2 or pv > p2_v[i]) and pv >= y and pv > thr_hi[i]:
                            _keep(vals, where, zkeep, i, 0, pv, s, lo_, ty - p1_t[i],
                                  p1_t[i], ZT[:, p1_q[i]], 1.0)
                            thr_hi[i] = min(vals[i, 0, 0], min(vals[i, 0, 1], vals[i, 0, 2]))
                        if (n_prev[i] < 2 or pv < p2_v[i]) and pv <= y and pv < thr_lo[i]:
                            _keep(vals, where, zkeep, i, 1, pv, s, lo_, ty - p1_t[i],
                                  p1_t[i], ZT[:, p1_q[i]], -1.0)
                            thr_lo[i] = max(vals[i, 1, 0], max(vals[i, 1, 1], vals[i, 1, 2]))
                    p2_v[i], p2_t[i] = p1_v[i], p1_t[i]
                    p1_v[i], p1_t[i], p1_q[i] = y, ty, q
                    n_prev[i] = min(n_prev[i] + 1, 2)
                if k == k_steps - 1 or (k + 1) * h >= tau_total:
                    # The segment's last sample (an event's left limit) against its one neighbour.
                    pv = p1_v[i]
                    lo_ = p2_t[i] - p1_t[i] if n_prev[i] >= 2 else 0.0
                    if (n_prev[i] < 2 or pv > p2_v[i]) and pv > thr_hi[i]:
                        _keep(vals, where, zkeep, i, 0, pv, s, lo_, 0.0, p1_t[i],
                              ZT[:, p1_q[i]], 1.0)
                        thr_hi[i] = min(vals[i, 0, 0], min(vals[i, 0, 1], vals[i, 0, 2]))
                    if (n_prev[i] < 2 or pv < p2_v[i]) and pv < thr_lo[i]:
                        _keep(vals, where, zkeep, i, 1, pv, s, lo_, 0.0, p1_t[i],
                              ZT[:, p1_q[i]], -1.0)
                        thr_lo[i] = max(vals[i, 1, 0], max(vals[i, 1, 1], vals[i, 1, 2]))
                    n_prev[i] = 0
            for c_ in range(N):
                z[c_] = ZT[c_, nq + 1]
            _gen_state(OMEGAS, a + s0 + length, z, n)
    # Polish: Newton on y' = 0 on the signal's Taylor polynomial about each candidate.
    C = np.empty((KL, N))
    QC = np.empty((KL, N))
    poly = np.empty(KL)
    for i in range(n_sig):
        # A sampled extremum far below the best cannot hide the maximum: between samples
        # (at most 0.15 rad of the fastest mode apart) a band-limited signal rises by well
        # under 1% of its range.
        top, bot = out[0, i], out[1, i]
        if top == bot:
            continue  # constant (a held state): the samples are exact
        margin = 0.05 * (top - bot)
        for side in range(2):
            sgn = 1.0 if side == 0 else -1.0
            best = out[side, i]
            for c in range(3):
                if where[i, side, c, 0] < 0:
                    continue
                if sgn * (best - vals[i, side, c]) > margin:
                    continue
                m = seg_mode[int(where[i, side, c, 0])]
                d_lo, d_hi = where[i, side, c, 1], where[i, side, c, 2]
                t_c = where[i, side, c, 3]
                _taylor(M[m], zkeep[i, side, c], C)
                _signal_poly(KIND[m, i], HR[m, i], QF[m, i], C, i, n, poly, QC)
                dt = 0.0
                for _ in range(8):
                    v, d1, d2 = _poly3(poly, dt)
                    if d2 == 0.0 or d2 * sgn > 0.0:
                        break
                    d_new = min(max(dt - d1 / d2, d_lo), d_hi)
                    if abs(d_new - dt) <= 1e-15 * max(1.0, abs(t_c + dt)):
                        break
                    dt = d_new
                    y = _poly3(poly, dt)[0]
                    if sgn * (y - best) > 0.0:
                        best = y
            out[side, i] = best
    return out


NOT_CONVERGED = 2


@njit(cache=True)
def _newton_step(A, r):
    """``A dx = r`` for the Newton step: Gaussian elimination with partial pivoting when
    ``A`` is well conditioned by its pivots, else least squares (as the reference path:
    a held or rank-deficient direction gets the minimum-norm step)."""
    n = A.shape[0]
    LU = A.copy()
    x = r.copy()
    big, small = 0.0, np.inf
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(LU[i, k]) > abs(LU[p, k]):
                p = i
        if p != k:
            for j in range(n):
                LU[k, j], LU[p, j] = LU[p, j], LU[k, j]
            x[k], x[p] = x[p], x[k]
        piv = abs(LU[k, k])
        big = max(big, piv)
        small = min(small, piv)
        if piv == 0.0:
            break
        for i in range(k + 1, n):
            f = LU[i, k] / LU[k, k]
            if f != 0.0:
                for j in range(k, n):
                    LU[i, j] -= f * LU[k, j]
                x[i] -= f * x[k]
    if n == 0 or not small > 1e-8 * big:
        return np.linalg.lstsq(A, r, EPS * n)[0]
    for k in range(n - 1, -1, -1):
        acc = x[k]
        for j in range(k + 1, n):
            acc -= LU[k, j] * x[j]
        x[k] = acc / LU[k, k]
    return x


@njit(cache=True)
def shoot(pm, moving, cyclic, t0, period, x, m, tol, max_newton, max_iterations,
          z_out, J_out, seg_t, seg_mode, seg_z, tr_t, tr_rule, tr_imm, tr_zb, tr_za, counts,
          info):
    """Newton on the period map from ``(x, m)``, as ``periodic._Shooter.newton`` with n = 1.

    ``moving[mode, state]`` says which states a mode's flow changes. On
    :data:`OK` ``x`` holds the orbit's start, ``counts[3]`` its mode, the
    buffers hold the last (converged) period and ``J_out`` its Jacobian;
    ``info`` = (iterations, residual). :data:`NOT_CONVERGED` and :data:`FALLBACK`
    leave the point to the general path.
    """
    n = x.shape[0]
    history = np.empty(max_newton)
    n_hist = 0
    window = 1e-9 * max(1.0, period)
    act = np.zeros(n, dtype=np.bool_)
    for it in range(1, max_newton + 1):
        info[0] = it
        st = run(pm, t0, t0 + period, x, m, True, max_iterations, window, z_out, J_out,
                 seg_t, seg_mode, seg_z, tr_t, tr_rule, tr_imm, tr_zb, tr_za, counts)
        if st != OK:
            return FALLBACK
        # Active states: not cyclic, changed by a visited mode's flow or by a reset.
        for i in range(n):
            act[i] = False
        for k in range(counts[1]):
            for i in range(n):
                if moving[seg_mode[k], i]:
                    act[i] = True
        for k in range(counts[2]):
            for i in range(n):
                if tr_zb[k, i] != tr_za[k, i]:
                    act[i] = True
        num, den = 0.0, 0.0
        n_act = 0
        for i in range(n):
            if cyclic[i]:
                act[i] = False
            if act[i]:
                num += (z_out[i] - x[i]) ** 2
                den += x[i] ** 2
                n_act += 1
        res = np.sqrt(num) / (1.0 + np.sqrt(den))
        info[1] = res
        if counts[0] != m:
            # The orbit's phase lies in another mode: restart from the mapped point.
            x[:] = z_out[:n]
            m = counts[0]
            history[n_hist] = res
            n_hist += 1
            continue
        if res <= tol:
            counts[3] = m
            return OK
        history[n_hist] = res
        n_hist += 1
        if n_hist >= 4:
            best = history[0]
            for q in range(1, n_hist - 3):
                best = min(best, history[q])
            if res > 0.5 * best:
                return NOT_CONVERGED
        idx = np.empty(n_act, dtype=np.int64)
        q = 0
        for i in range(n):
            if act[i]:
                idx[q] = i
                q += 1
        A = np.empty((n_act, n_act))
        r = np.empty(n_act)
        for a in range(n_act):
            r[a] = -(z_out[idx[a]] - x[idx[a]])
            for b in range(n_act):
                A[a, b] = J_out[idx[a], idx[b]] - (1.0 if a == b else 0.0)
        dx = _newton_step(A, r)
        for a in range(n_act):
            if not np.isfinite(dx[a]):
                return NOT_CONVERGED
        for a in range(n_act):
            x[idx[a]] += dx[a]
        for i in range(n):
            if not act[i] and not cyclic[i]:
                x[i] = z_out[i]
    return NOT_CONVERGED


SKIP = 3  # a point the caller handles itself (invalid parameters)
THETA = 0.5
BALANCED = 2.0


@njit(cache=True)
def _terms(x):
    K, term = 1, 1.0
    while K < TAYLOR and (term > 1e-18 or K < 8):
        term *= x / K
        K += 1
    return K


@njit(cache=True)
def _signal_terms(rows, quads, kind, n):
    """Every signal as a sum of terms ``c z[a] z[b]`` on the augmented state, per mode (an
    affine entry pairs with the constant input ``z[n] = 1``): the forms are sparse, so a
    sample costs a few products instead of a dense ``z^T Q z``. Returns (ptr, a, b, c) with
    signal ``i`` of mode ``m`` in ``ptr[m, i]:ptr[m, i + 1]``."""
    nm, n_sig, N = rows.shape
    count = 0
    for m in range(nm):
        for i in range(n_sig):
            if kind[m, i] == 0:
                for j in range(N):
                    if rows[m, i, j] != 0.0:
                        count += 1
            else:
                for j in range(N):
                    for k in range(j, N):
                        if quads[m, i, j, k] != 0.0 or quads[m, i, k, j] != 0.0:
                            count += 1
    ptr = np.zeros((nm, n_sig + 1), dtype=np.int64)
    ta = np.empty(count, dtype=np.int64)
    tb = np.empty(count, dtype=np.int64)
    tc = np.empty(count)
    t = 0
    for m in range(nm):
        for i in range(n_sig):
            ptr[m, i] = t
            if kind[m, i] == 0:
                for j in range(N):
                    if rows[m, i, j] != 0.0:
                        ta[t], tb[t], tc[t] = j, n, rows[m, i, j]
                        t += 1
            else:
                for j in range(N):
                    for k in range(j, N):
                        v = quads[m, i, j, j] if j == k else quads[m, i, j, k] + quads[m, i, k, j]
                        if quads[m, i, j, k] != 0.0 or quads[m, i, k, j] != 0.0:
                            ta[t], tb[t], tc[t] = j, k, v
                            t += 1
        ptr[m, n_sig] = t
    return ptr, ta, tb, tc


@njit(cache=True)
def point_pack(M, G, n_guards, rows, quads, resets, cond_rows, omegas, n, rule_ptr,
               rule_guard, rule_direction, rule_target, cond_ptr, cond_strict, want, kind,
               rho_phys):
    """Everything the kernel needs for one parameter set, from its raw arrays.

    The search step per mode: half a radian of the fastest eigenvalue (the
    physical block's, ``rho_phys``, and the forcing's) and a balanced ``|M h|``
    of at most :data:`BALANCED`.
    """
    nm, N, _ = M.shape
    L, beta = setup(M, G, n_guards)
    w = 0.0
    for j in range(omegas.shape[0]):
        w = max(w, abs(omegas[j]))
    H = np.empty(nm)
    xmax = 0.0
    for i in range(nm):
        rho = max(w, rho_phys[i])
        h = np.inf
        if rho > 0:
            h = THETA / rho
        if beta[i] > 0:
            h = min(h, BALANCED / beta[i])
        if not np.isfinite(h):
            h = 1.0  # no flow at all: any step is exact
        H[i] = h
        xmax = max(xmax, beta[i] * h)
    K = _terms(xmax)
    # Filled per mode on its first visit (_prepare_mode).
    T = np.empty((nm, K, N, N))
    PHI = np.empty((nm, N, N))
    NODES = np.empty((nm, GAUSS_X.shape[0] + 1, N, N))
    READY = np.zeros(nm, dtype=np.bool_)
    pm = (M, H, PHI, T, L, n_guards, rule_ptr, rule_guard, rule_direction, rule_target,
          resets, cond_ptr, cond_rows, cond_strict, want, G, omegas, n, NODES, READY)
    # The extremum polish works on the series about a sample, within a quarter step of it
    # (neighbouring samples are at most 0.19 steps apart).
    ptr, ta, tb, tc = _signal_terms(rows, quads, kind, n)
    sig = (kind, rows, quads, _terms(0.25 * xmax), ptr, ta, tb, tc)
    return pm, sig


@njit(cache=True)
def sweep_points(start, col, periods, rho_all, M_all, G_all, rows_all, quads_all, resets_all,
                 cond_all, omegas_all, x0_all, n_guards, rule_ptr, rule_guard, rule_direction,
                 rule_target, cond_ptr, cond_strict, want, kind, cyclic, n, initial_mode, t0,
                 tol, max_newton, max_iterations, warmup, have_guess, guess_x, guess_m,
                 values, x_out, m_out, stats, jac, act_out, n_tr, entries, share, iters):
    """Steady states of consecutive sweep points from ``start``, each continuing from the last.

    Stops at the first point it cannot finish (invalid parameters, no
    convergence, a fallback): returns (index, status) with index ``len(col)``
    when all are done. After two points with the same orbit structure (start
    mode, transitions per period) the guess is their secant extrapolation in
    the swept ``values``: Newton then starts a step of the sweep closer.
    Per point: the orbit start ``x_out``/``m_out``, metrics ``stats`` (max,
    min, integral, integral of the square), the period map's Jacobian ``jac``
    and its active states ``act_out`` (the Floquet multipliers are the
    eigenvalues of that block: the caller takes them in bulk), transitions and
    entries per mode, time share per mode.
    """
    K = col.shape[0]
    nm = M_all.shape[1]
    N = M_all.shape[2]
    cap = 4096
    z_out = np.empty(N)
    J = np.empty((N, n))
    seg_t = np.empty((cap + 1, 2))
    seg_mode = np.empty(cap + 1, dtype=np.int64)
    seg_z = np.empty((cap + 1, N))
    tr_t = np.empty(cap)
    tr_rule = np.empty(cap, dtype=np.int64)
    tr_imm = np.empty(cap, dtype=np.bool_)
    tr_zb = np.empty((cap, N))
    tr_za = np.empty((cap, N))
    counts = np.zeros(4, dtype=np.int64)
    info = np.zeros(2)
    x = guess_x.copy()
    m = guess_m
    n_done = 0  # points finished in this call (the secant predictor needs two)
    for k in range(start, K):
        c = col[k]
        if c < 0:
            return k, SKIP
        pm, sig = point_pack(M_all[c], G_all[c], n_guards, rows_all[c], quads_all[c],
                             resets_all[c], cond_all[c], omegas_all[c], n, rule_ptr,
                             rule_guard, rule_direction, rule_target, cond_ptr, cond_strict,
                             want, kind, rho_all[c])
        T = periods[k]
        moving = np.zeros((nm, n), dtype=np.bool_)
        for i in range(nm):
            for a in range(n):
                for b in range(N):
                    if M_all[c, i, a, b] != 0.0:
                        moving[i, a] = True
        if n_done >= 2 and m_out[k - 1] == m_out[k - 2] and n_tr[k - 1] == n_tr[k - 2] \
                and values[k - 1] != values[k - 2]:
            r = (values[k] - values[k - 1]) / (values[k - 1] - values[k - 2])
            for a in range(n):
                x[a] = x_out[k - 1, a] + r * (x_out[k - 1, a] - x_out[k - 2, a])
        if not have_guess:
            x[:] = x0_all[c]
            m = initial_mode
            st = run(pm, t0, t0 + warmup * T, x, m, False, max_iterations,
                     1e-9 * max(1.0, warmup * T), z_out, J, seg_t, seg_mode, seg_z, tr_t,
                     tr_rule, tr_imm, tr_zb, tr_za, counts)
            if st != OK:
                return k, st
            x[:] = z_out[:n]
            m = counts[0]
        st = shoot(pm, moving, cyclic, t0, T, x, m, tol, max_newton, max_iterations, z_out,
                   J, seg_t, seg_mode, seg_z, tr_t, tr_rule, tr_imm, tr_zb, tr_za, counts, info)
        if st != OK:
            return k, st
        m = counts[3]
        ns, nt = counts[1], counts[2]
        x_out[k] = x
        m_out[k] = m
        iters[k] = info[0]
        stats[k] = metrics(pm, sig, t0, t0 + T, seg_t, seg_mode, seg_z, ns)
        act = np.zeros(n, dtype=np.bool_)
        for s in range(ns):
            for a in range(n):
                if moving[seg_mode[s], a]:
                    act[a] = True
        for s in range(nt):
            for a in range(n):
                if tr_zb[s, a] != tr_za[s, a]:
                    act[a] = True
        for a in range(n):
            act_out[k, a] = act[a] and not cyclic[a]
            for b in range(n):
                jac[k, a, b] = J[a, b]
        n_tr[k] = nt
        for i in range(nm):
            entries[k, i] = 0
            share[k, i] = 0.0
        for s in range(nt):
            entries[k, rule_target[tr_rule[s]]] += 1
        for s in range(ns):
            lo = min(max(seg_t[s, 0], t0), t0 + T)
            hi = min(max(seg_t[s, 1], t0), t0 + T)
            share[k, seg_mode[s]] += (hi - lo) / T
        have_guess = True
        n_done += 1
    return K, OK
