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
BLOCK = 32  # search steps per block (as the numpy path)
GAUSS_X, GAUSS_W = np.polynomial.legendre.leggauss(8)  # per-step quadrature of the metrics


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
    K, N, _ = T.shape
    E = T[K - 1].copy()
    for k in range(K - 2, -1, -1):
        for i in range(N):
            for j in range(N):
                E[i, j] = E[i, j] * tau + T[k, i, j]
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
def _flags(g, g1, g2, taus, cur, nsteps, ng):
    """Steps that may hide a crossing (as ``events._flag_steps``)."""
    out = np.zeros((nsteps, ng), dtype=np.bool_)
    for i in range(ng):
        prev = cur[i] if cur[i] != 0.0 else _sign(g[0, i])
        for j in range(nsteps):
            nxt = _sign(g[j + 1, i])
            if nxt == 0.0:
                nxt = prev
            cross = prev * nxt < 0.0
            prev = nxt
            hj = taus[j + 1] - taus[j]
            turn = _sign(g1[j, i]) * _sign(g1[j + 1, i]) < 0.0
            reach = (abs(g[j, i]) <= abs(g1[j, i]) * hj * 1.01) and \
                (abs(g[j + 1, i]) <= abs(g1[j + 1, i]) * hj * 1.01)
            inflect = _sign(g2[j, i]) * _sign(g2[j + 1, i]) < 0.0
            reach1 = (abs(g1[j, i]) <= abs(g2[j, i]) * hj * 1.01) and \
                (abs(g1[j + 1, i]) <= abs(g2[j + 1, i]) * hj * 1.01)
            small = abs(g[j, i]) <= (abs(g1[j, i]) + abs(g2[j, i]) * hj) * hj * 1.01
            out[j, i] = cross or (turn and (reach or inflect)) or (inflect and reach1 and small)
    return out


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
def prepare(M, h, K):
    """Per-mode data for step ``h``: ``T_k = M^k / k!`` (``k < K``), ``PHI = expm(M h)`` and
    the exponentials at the quadrature nodes of a whole step (``NODES[q]``, ``q < 8``)."""
    N = M.shape[0]
    T = np.zeros((K, N, N))
    for i in range(N):
        T[0, i, i] = 1.0
    for k in range(1, K):
        T[k] = _matmul(M, T[k - 1]) / k
    nq = GAUSS_X.shape[0]
    NODES = np.empty((nq, N, N))
    for q in range(nq):
        NODES[q] = _expm_taylor(T, 0.5 * h * (1.0 + GAUSS_X[q]))
    return T, _expm_taylor(T, h), NODES


@njit(cache=True)
def setup(M, G, n_guards, rows, quads):
    """Per-parameter-set data: guard ladders ``G, G M, G M^2``, balanced norms of the modes,
    and the signals' slope rows (``H M``, ``H M^2``) and slope forms (``Q M + M^T Q`` and
    its derivative)."""
    nm, N, _ = M.shape
    gm = G.shape[1]
    n_sig = rows.shape[1]
    L = np.zeros((nm, 3 * gm, N))
    HM = np.zeros((nm, n_sig, N))
    HMM = np.zeros((nm, n_sig, N))
    QA = np.zeros((nm, n_sig, N, N))
    QB = np.zeros((nm, n_sig, N, N))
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
        for i in range(n_sig):
            for j in range(N):
                s = 0.0
                for k in range(N):
                    s += rows[m, i, k] * M[m, k, j]
                HM[m, i, j] = s
            for j in range(N):
                s = 0.0
                for k in range(N):
                    s += HM[m, i, k] * M[m, k, j]
                HMM[m, i, j] = s
            nz = False
            for a in range(N):
                for b in range(N):
                    if quads[m, i, a, b] != 0.0:
                        nz = True
            if nz:
                QM = _matmul(quads[m, i], M[m])
                QA[m, i] = QM + QM.T
                AM = _matmul(QA[m, i], M[m])
                QB[m, i] = AM + AM.T
        beta[m] = balanced_norm(M[m])
    return L, beta, HM, HMM, QA, QB


@njit(cache=True)
def prepare_all(M, H, K):
    """:func:`prepare` for every mode (one call: a sweep point pays one dispatch)."""
    nm, N, _ = M.shape
    T = np.empty((nm, K, N, N))
    PHI = np.empty((nm, N, N))
    NODES = np.empty((nm, GAUSS_X.shape[0], N, N))
    for i in range(nm):
        T[i], PHI[i], NODES[i] = prepare(M[i], H[i], K)
    return T, PHI, NODES


@njit(cache=True)
def balanced_norms(M):
    """:func:`balanced_norm` of every mode."""
    out = np.empty(M.shape[0])
    for i in range(M.shape[0]):
        out[i] = balanced_norm(M[i])
    return out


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
def _search(M, P, T, L, ng, h, t_a, z_a, t_end, signs, want, offsets,
            f_guard, f_t, f_dir, f_z, z_final):
    """Earliest crossings after ``t_a``: (count, status); count 0 means none up to ``t_end``.

    Found crossings (simultaneous within the time tolerance) are in ``f_*``;
    with none, ``z_final`` is the state at ``t_end``.
    """
    N = z_a.shape[0]
    if ng == 0:
        _propagate(P, T, h, z_a, t_end - t_a, z_final)
        return 0, OK
    cur = signs.copy()
    t_b = t_a
    z_b = z_a.copy()
    done = 0
    Vt = np.empty((T.shape[0], N))
    coef = np.empty((3, T.shape[0]))
    zc = np.empty(N)
    vals_b = np.empty(3 * ng)
    for q in range(3 * ng):
        vals_b[q] = _dot(L[q], z_b) - (offsets[q] if q < ng else 0.0)
    Z = np.empty((BLOCK, N))
    V = np.empty((BLOCK + 1, 3 * ng))
    taus = np.empty(BLOCK + 1)
    while t_b < t_end:
        steps = int(np.ceil((t_end - t_b) / h - 1e-12))
        steps = max(1, min(BLOCK, steps))
        for j in range(steps + 1):
            taus[j] = t_a + h * (done + j)
        taus[0] = t_b
        _matvec(P, z_b, Z[0])
        for j in range(1, steps):
            _matvec(P, Z[j - 1], Z[j])
        if taus[steps] > t_end:
            base = z_b if steps == 1 else Z[steps - 2]
            _propagate(P, T, h, base, t_end - taus[steps - 1], zc)
            Z[steps - 1] = zc
            taus[steps] = t_end
        for q in range(N):
            if not np.isfinite(Z[steps - 1, q]):
                return 0, FALLBACK
        V[0] = vals_b
        for j in range(steps):
            for q in range(3 * ng):
                V[j + 1, q] = _dot(L[q], Z[j]) - (offsets[q] if q < ng else 0.0)
        g = V[: steps + 1, :ng]
        g1 = V[: steps + 1, ng:2 * ng]
        g2 = V[: steps + 1, 2 * ng:]
        fl = _flags(g, g1, g2, taus, cur, steps, ng)
        for j in range(steps):
            count = 0
            for i in range(ng):
                if not fl[j, i]:
                    continue
                zj = z_b if j == 0 else Z[j - 1]
                s_start = cur[i] if j == 0 else _sign_or(g[j, i], cur[i])
                tau, dr = _first_crossing(L, ng, i, zj, M, taus[j + 1] - taus[j], s_start,
                                          want[i, 0], want[i, 1], offsets[i], Z[j], Vt, coef,
                                          zc)
                if dr != 0.0:
                    f_guard[count] = i
                    f_t[count] = taus[j] + tau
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
                        tmpz = f_z[q].copy()
                        f_z[q] = f_z[q - 1]
                        f_z[q - 1] = tmpz
                        q -= 1
                tol = 1e-12 * max(1.0, abs(f_t[0]))
                keep = 0
                for p in range(count):
                    if f_t[p] <= f_t[0] + tol:
                        keep += 1
                return keep, OK
        for i in range(ng):
            cur[i] = _sign_or(g[steps, i], cur[i])
        t_b = taus[steps]
        z_b[:] = Z[steps - 1]
        done += steps
        vals_b[:] = V[steps]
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
    (M, H, PHI, T, L, NG, TP, TG, TD, TT, TR, CP, CR, CS, WANT, G, OMEGAS, n) = pm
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
    while True:
        ng = NG[m]
        Mm = M[m]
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
                                offsets, f_guard, f_t, f_dir, f_z, z_final)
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
def _signal(kind, Hr, Q, z):
    if kind == 0:
        return _dot(Hr, z)
    return _quad(Q, z)


@njit(cache=True)
def _quad(Q, z):
    """``z^T Q z`` for symmetric ``Q``: ``u = Q z`` by columns (rows of ``Q``), then ``z . u``."""
    N = z.shape[0]
    s = 0.0
    for b in range(N):
        zb = z[b]
        if zb == 0.0:
            continue
        acc = 0.0
        for a in range(N):
            acc += Q[b, a] * z[a]
        s += zb * acc
    return s


@njit(cache=True)
def _slopes(kind, HM, HMM, A, B, z):
    if kind == 0:
        return _dot(HM, z), _dot(HMM, z)
    return _signal(1, HM, A, z), _signal(1, HM, B, z)


@njit(cache=True)
def _keep(vals, where, i, side, y, seg, step, t_node, length, tau, sgn):
    """Keep the three best samples of signal ``i``, one per sub-step; returns the slot or -1.

    ``where`` holds (segment, sample time, sub-step length, sample offset in it, sub-step).
    """
    worst = 0
    for c in range(3):
        if where[i, side, c, 0] == seg and where[i, side, c, 4] == step:
            if sgn * (y - vals[i, side, c]) > 0.0:
                vals[i, side, c] = y
                where[i, side, c, 1] = t_node
                where[i, side, c, 3] = tau
                return c
            return -1
        if sgn * (vals[i, side, worst] - vals[i, side, c]) > 0.0:
            worst = c
    if sgn * (y - vals[i, side, worst]) > 0.0:
        vals[i, side, worst] = y
        where[i, side, worst, 0] = seg
        where[i, side, worst, 1] = t_node
        where[i, side, worst, 2] = length
        where[i, side, worst, 3] = tau
        where[i, side, worst, 4] = step
        return worst
    return -1


@njit(cache=True)
def metrics(pm, sig, t_lo, t_hi, seg_t, seg_mode, seg_z, n_seg):
    """Max, min, time integral and integral of the square of every signal over ``[t_lo, t_hi]``.

    ``sig`` holds per mode and signal the kind (0 affine row, 1 quadratic
    form), the rows ``H, H M, H M^2`` and the forms ``Q``, ``Q M + M^T Q`` and
    its derivative. Integrals: 8-point Gauss-Legendre on every search step
    (band-limited integrands on steps of at most half a radian of the fastest
    mode: exact to rounding). Extrema: samples at the nodes and both ends of
    every step (left limits at events count), the three best sub-steps of each
    signal polished by Newton on ``y' = 0``. Returns an array of shape (4, n_sig).
    """
    (M, H, PHI, T, L, NG, TP, TG, TD, TT, TR, CP, CR, CS, WANT, G, OMEGAS, n) = pm
    (KIND, HR, HMR, HMMR, QF, QA, QB, NODES) = sig
    N = M.shape[1]
    n_sig = KIND.shape[1]
    nq = GAUSS_X.shape[0]
    out = np.zeros((4, n_sig))
    vals = np.empty((n_sig, 2, 3))
    vals[:, 0, :] = -np.inf
    vals[:, 1, :] = np.inf
    where = np.full((n_sig, 2, 3, 5), -1.0)
    step_id = 0  # segment, sub-step offset, length, best tau
    K = T.shape[1]
    V = np.empty((K, N))
    VL = np.empty((K, N))  # a Newton step may reach a whole step: all the series terms
    zn = np.empty(N)
    z = np.empty(N)
    zkeep = np.zeros((n_sig, 2, 3, N))  # state at each candidate's best sample
    thr_hi = np.full(n_sig, -np.inf)  # the worst of the three kept (a sample must beat it)
    thr_lo = np.full(n_sig, np.inf)
    s_hi = np.empty(n_sig)  # best samples of the current step, and which node
    s_lo = np.empty(n_sig)
    q_hi = np.zeros(n_sig, dtype=np.int64)
    q_lo = np.zeros(n_sig, dtype=np.int64)
    Zs = np.empty((nq + 2, N))
    tq = np.empty(nq + 2)
    u = np.empty(N)
    for s in range(n_seg):
        a = max(seg_t[s, 0], t_lo)
        b = min(seg_t[s, 1], t_hi)
        if b <= a:
            continue
        m = seg_mode[s]
        h = H[m]
        _propagate(PHI[m], T[m], h, seg_z[s], a - seg_t[s, 0], z)
        _gen_state(OMEGAS, a, z, n)
        tau_total = b - a
        k_steps = max(1, int(np.ceil(tau_total / h - 1e-12)))
        for k in range(k_steps):
            s0 = k * h
            length = min(h, tau_total - s0)
            if length <= 0.0:
                break
            full = length == h
            step_id += 1
            if not full:
                _taylor(M[m], z, V)
            for i in range(n_sig):
                s_hi[i] = -np.inf
                s_lo[i] = np.inf
            for q in range(nq + 2):
                if q == nq and k > 0:
                    continue  # the start of this step is the end of the last
                if q < nq:
                    tau = 0.5 * length * (1.0 + GAUSS_X[q])
                    w = 0.5 * length * GAUSS_W[q]
                    if full:
                        _matvec(NODES[m, q], z, zn)
                    else:
                        _horner_vec(V, tau, zn)
                elif q == nq:
                    tau, w = 0.0, 0.0
                    zn[:] = z
                else:
                    tau, w = length, 0.0
                    if full:
                        _matvec(PHI[m], z, zn)
                    else:
                        _horner_vec(V, tau, zn)
                tq[q] = tau
                Zs[q] = zn
                for i in range(n_sig):
                    # Inline: states are unit rows; no array views in this innermost loop.
                    if i < n:
                        y = zn[i]
                    elif KIND[m, i] == 0:
                        y = 0.0
                        for c_ in range(N):
                            y += HR[m, i, c_] * zn[c_]
                    else:
                        # u = Q z by columns (Q symmetric: rows are contiguous), y = z . u.
                        for c_ in range(N):
                            u[c_] = 0.0
                        for d_ in range(N):
                            zd_ = zn[d_]
                            if zd_ != 0.0:
                                for c_ in range(N):
                                    u[c_] += QF[m, i, d_, c_] * zd_
                        y = 0.0
                        for c_ in range(N):
                            y += zn[c_] * u[c_]
                    if w != 0.0:
                        out[2, i] += w * y
                        out[3, i] += w * y * y
                    if y > s_hi[i]:
                        s_hi[i] = y
                        q_hi[i] = q
                    if y < s_lo[i]:
                        s_lo[i] = y
                        q_lo[i] = q
            # The step's best samples become candidates (one bookkeeping call per step).
            for i in range(n_sig):
                if s_hi[i] > thr_hi[i]:
                    tau = tq[q_hi[i]]
                    c = _keep(vals, where, i, 0, s_hi[i], s, step_id, a + s0 + tau, length,
                              tau, 1.0)
                    if c >= 0:
                        zkeep[i, 0, c] = Zs[q_hi[i]]
                    thr_hi[i] = min(vals[i, 0, 0], min(vals[i, 0, 1], vals[i, 0, 2]))
                if s_lo[i] < thr_lo[i]:
                    tau = tq[q_lo[i]]
                    c = _keep(vals, where, i, 1, s_lo[i], s, step_id, a + s0 + tau, length,
                              tau, -1.0)
                    if c >= 0:
                        zkeep[i, 1, c] = Zs[q_lo[i]]
                    thr_lo[i] = max(vals[i, 1, 0], max(vals[i, 1, 1], vals[i, 1, 2]))
            z[:] = Zs[nq + 1]
            _gen_state(OMEGAS, a + s0 + length, z, n)
    # Polish: Newton on y' = 0 from each candidate's best sample, on the Taylor series of
    # the flow (steps within one search step, where the series is exact to rounding).
    for i in range(n_sig):
        # A sampled candidate far below the best cannot hide the maximum: between samples
        # (at most 0.19 h apart, h half a radian of the fastest mode) a band-limited signal
        # rises by well under 1% of its range.
        top = max(vals[i, 0, 0], max(vals[i, 0, 1], vals[i, 0, 2]))
        bot = min(vals[i, 1, 0], min(vals[i, 1, 1], vals[i, 1, 2]))
        margin = 0.05 * (top - bot)
        for side in range(2):
            sgn = 1.0 if side == 0 else -1.0
            best = -np.inf if side == 0 else np.inf
            lead = top if side == 0 else bot
            for c in range(3):
                if where[i, side, c, 0] < 0:
                    continue
                y_c = vals[i, side, c]
                if sgn * (y_c - best) > 0.0:
                    best = y_c
                if sgn * (lead - y_c) > margin:
                    continue
                s = int(where[i, side, c, 0])
                m = seg_mode[s]
                t_c = where[i, side, c, 1]
                lo = t_c - where[i, side, c, 3]
                hi = lo + where[i, side, c, 2]
                zc = zkeep[i, side, c].copy()
                for _ in range(8):
                    d1, d2 = _slopes(KIND[m, i], HMR[m, i], HMMR[m, i], QA[m, i], QB[m, i], zc)
                    if d2 == 0.0 or d2 * sgn > 0.0:
                        break
                    t_new = min(max(t_c - d1 / d2, lo), hi)
                    dt = t_new - t_c
                    if abs(dt) <= 1e-15 * max(1.0, abs(t_c)):
                        break
                    _taylor(M[m], zc, VL)
                    _horner_vec(VL, dt, zn)
                    _gen_state(OMEGAS, t_new, zn, n)
                    zc[:] = zn
                    t_c = t_new
                    y = _signal(KIND[m, i], HR[m, i], QF[m, i], zc)
                    if sgn * (y - best) > 0.0:
                        best = y
            out[side, i] = best
    return out


NOT_CONVERGED = 2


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
        dx = np.linalg.lstsq(A, r, EPS * n_act)[0]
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
def point_pack(M, G, n_guards, rows, quads, resets, cond_rows, omegas, n, rule_ptr,
               rule_guard, rule_direction, rule_target, cond_ptr, cond_strict, want, kind,
               rho_phys):
    """Everything the kernel needs for one parameter set, from its raw arrays.

    The search step per mode: half a radian of the fastest eigenvalue (the
    physical block's, ``rho_phys``, and the forcing's) and a balanced ``|M h|``
    of at most :data:`BALANCED`.
    """
    nm, N, _ = M.shape
    L, beta, HM, HMM, QA, QB = setup(M, G, n_guards, rows, quads)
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
    T, PHI, NODES = prepare_all(M, H, _terms(xmax))
    pm = (M, H, PHI, T, L, n_guards, rule_ptr, rule_guard, rule_direction, rule_target,
          resets, cond_ptr, cond_rows, cond_strict, want, G, omegas, n)
    sig = (kind, rows, HM, HMM, quads, QA, QB, NODES)
    return pm, sig


@njit(cache=True)
def sweep_points(start, col, periods, rho_all, M_all, G_all, rows_all, quads_all, resets_all,
                 cond_all, omegas_all, x0_all, n_guards, rule_ptr, rule_guard, rule_direction,
                 rule_target, cond_ptr, cond_strict, want, kind, cyclic, n, initial_mode, t0,
                 tol, max_newton, max_iterations, warmup, have_guess, guess_x, guess_m,
                 x_out, m_out, stats, mults, n_mults, n_tr, entries, share, iters):
    """Steady states of consecutive sweep points from ``start``, each continuing from the last.

    Stops at the first point it cannot finish (invalid parameters, no
    convergence, a fallback): returns (index, status) with index ``len(col)``
    when all are done. Per point: the orbit start ``x_out``/``m_out``, metrics
    ``stats`` (max, min, integral, integral of the square), Floquet
    multipliers, transitions and entries per mode, time share per mode.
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
        na = 0
        for a in range(n):
            if cyclic[a]:
                act[a] = False
            if act[a]:
                na += 1
        idx = np.empty(na, dtype=np.int64)
        q = 0
        for a in range(n):
            if act[a]:
                idx[q] = a
                q += 1
        A = np.empty((na, na), dtype=np.complex128)
        for a in range(na):
            for b in range(na):
                A[a, b] = J[idx[a], idx[b]]
        n_mults[k] = na
        if na:
            ev = np.linalg.eigvals(A)
            for a in range(na):
                mults[k, a] = ev[a]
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
    return K, OK
