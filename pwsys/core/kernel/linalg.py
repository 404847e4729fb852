"""Small dense algebra for the kernel: loops numba compiles to tight machine code.

Every matrix here is the size of a model's augmented state (a few to a few
dozen), far below where BLAS pays off; plain loops avoid its call overhead and
its threads.
"""

from __future__ import annotations

import numpy as np
from numba import njit

EPS = np.finfo(np.float64).eps


@njit(cache=True)
def matvec(A, x, out):
    """``out = A @ x``, column by column (the row sums are independent chains)."""
    n, m = A.shape
    for i in range(n):
        out[i] = 0.0
    for j in range(m):
        xj = x[j]
        if xj != 0.0:
            for i in range(n):
                out[i] += A[i, j] * xj


@njit(cache=True)
def dot(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(cache=True)
def matmul(A, B):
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
def quad(Q, z):
    """``z^T Q z``."""
    N = z.shape[0]
    s = 0.0
    for i in range(N):
        zi = z[i]
        if zi != 0.0:
            acc = 0.0
            for j in range(N):
                acc += Q[i, j] * z[j]
            s += zi * acc
    return s


@njit(cache=True)
def taylor(M, z, V):
    """``V[k] = M^k z / k!`` for ``k < len(V)``: the Taylor coefficients of ``expm(M t) z``."""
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
def horner_vec(V, tau, out):
    """``out = sum_k V[k] tau^k``."""
    K, N = V.shape
    for i in range(N):
        out[i] = V[K - 1, i]
    for k in range(K - 2, -1, -1):
        for i in range(N):
            out[i] = out[i] * tau + V[k, i]


@njit(cache=True)
def horner(c, tau):
    """``sum_k c[k] tau^k``."""
    s = c[c.shape[0] - 1]
    for k in range(c.shape[0] - 2, -1, -1):
        s = s * tau + c[k]
    return s


@njit(cache=True)
def expm_taylor_into(T, tau, E):
    """``E = expm(M tau) = sum_k T_k tau^k`` in place (``T_k = M^k / k!``), for ``tau <= h``."""
    K, N, _ = T.shape
    for i in range(N):
        for j in range(N):
            E[i, j] = T[K - 1, i, j]
    for k in range(K - 2, -1, -1):
        for i in range(N):
            for j in range(N):
                E[i, j] = E[i, j] * tau + T[k, i, j]


@njit(cache=True)
def sign(v):
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@njit(cache=True)
def sign_or(v, fallback):
    return sign(v) if v != 0.0 else fallback


@njit(cache=True)
def generator_state(omegas, t, z, n):
    """Set the input generator's part of ``z`` to its exact value at ``t``:
    ``[1, sin w1 t, cos w1 t, ...]`` after the ``n`` physical states."""
    z[n] = 1.0
    for k in range(omegas.shape[0]):
        ph = omegas[k] * t
        z[n + 1 + 2 * k] = np.sin(ph)
        z[n + 2 + 2 * k] = np.cos(ph)


@njit(cache=True)
def copy_into(dst, src):
    """``dst[:] = src`` for vectors of one length (a loop: numba's broadcasting
    assignment compiles a shape-checking error path, seconds of a cold compile)."""
    for i in range(dst.shape[0]):
        dst[i] = src[i]


@njit(cache=True)
def copy_matrix(dst, src):
    """``dst[:, :] = src`` for matrices of one shape (see :func:`copy_into`)."""
    for i in range(dst.shape[0]):
        for j in range(dst.shape[1]):
            dst[i, j] = src[i, j]


@njit(cache=True)
def generator_states(omegas, t, out):
    """:func:`generator_state` at each time ``t[i]``, into row ``i`` of ``out``."""
    for i in range(t.shape[0]):
        generator_state(omegas, t[i], out[i], 0)


@njit(cache=True)
def balanced_norm(M):
    """1-norm of ``M`` after diagonal (power-of-two) balancing, Osborne's iteration.

    Diagonal scaling leaves the entrywise rounding of ``M^k`` unchanged, so this
    norm, not that of ``M`` in its mixed physical units, says how fast the Taylor
    terms ``(M tau)^k / k!`` decay.
    """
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
def solve(A, r):
    """``A x = r``: Gaussian elimination with partial pivoting when ``A`` is well
    conditioned by its pivots, else the minimum-norm least-squares solution
    (:func:`least_squares`: a held or rank-deficient direction gets no step)."""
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
        return least_squares(A, r, EPS * n)
    for k in range(n - 1, -1, -1):
        acc = x[k]
        for j in range(k + 1, n):
            acc -= LU[k, j] * x[j]
        x[k] = acc / LU[k, k]
    return x


@njit(cache=True)
def least_squares(A, r, rcond):
    """Minimum-norm least-squares solution of ``A x = r`` (``A`` square), as LAPACK's
    ``gelsd`` gives it: singular values below ``rcond`` times the largest count as zero.

    One-sided Jacobi SVD (Hestenes): plane rotations ``V`` make the columns of
    ``A V = U S`` orthogonal; a loop of a few dozen lines instead of LAPACK, whose
    numba wrapper costs seconds of every cold compile for a path Newton rarely takes.
    """
    n = A.shape[0]
    U = A.copy()
    V = np.zeros((n, n))
    for i in range(n):
        V[i, i] = 1.0
    for _ in range(60):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                a, b, g = 0.0, 0.0, 0.0
                for i in range(n):
                    a += U[i, p] * U[i, p]
                    b += U[i, q] * U[i, q]
                    g += U[i, p] * U[i, q]
                if g == 0.0 or abs(g) <= EPS * np.sqrt(a * b):
                    continue
                rotated = True
                zeta = (b - a) / (2.0 * g)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                c = 1.0 / np.sqrt(1.0 + t * t)
                s = c * t
                for i in range(n):
                    up, uq = U[i, p], U[i, q]
                    U[i, p] = c * up - s * uq
                    U[i, q] = s * up + c * uq
                    vp, vq = V[i, p], V[i, q]
                    V[i, p] = c * vp - s * vq
                    V[i, q] = s * vp + c * vq
        if not rotated:
            break
    sigma = np.zeros(n)
    top = 0.0
    for j in range(n):
        acc = 0.0
        for i in range(n):
            acc += U[i, j] * U[i, j]
        sigma[j] = np.sqrt(acc)
        top = max(top, sigma[j])
    x = np.zeros(n)
    for j in range(n):
        if not sigma[j] > rcond * top:
            continue
        coef = 0.0
        for i in range(n):
            coef += U[i, j] * r[i]
        coef /= sigma[j] * sigma[j]  # u_j = U[:, j] / sigma_j, so u_j . r / sigma_j
        for i in range(n):
            x[i] += coef * V[i, j]
    return x
