"""The exact flow of each mode of one parameter set, as the kernel steps it.

Every mode is ``z' = M z`` on the input-augmented state. Its search step ``h``
is half a radian of its fastest eigenvalue (and of the forcing) and keeps the
balanced ``|M| h`` at most :data:`BALANCED`, so the Taylor series
``expm(M tau) = sum_k M^k tau^k / k!`` is exact to rounding for ``tau <= h``
with :func:`terms` terms. :func:`pack` gathers what the kernel needs for one
parameter set; a mode's series and step propagator ``PHI = expm(M h)`` are
made on its first visit (:func:`prepare_mode`), so a run pays only for the
modes it enters.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .linalg import balanced_norm, copy_into, expm_taylor_into, matmul, matvec

THETA = 0.5  # radians of the fastest mode per search step
BALANCED = 2.0  # largest balanced |M h| of a step
TAYLOR = 30  # most series terms


@njit(cache=True)
def terms(x):
    """Series terms that make ``sum_k x^k / k!`` exact to rounding (at least 8)."""
    K, term = 1, 1.0
    while K < TAYLOR and (term > 1e-18 or K < 8):
        term *= x / K
        K += 1
    return K


@njit(cache=True)
def ladders(M, G, n_guards):
    """Per mode the guard rows and their first two time derivatives, ``[G; G M; G M^2]``."""
    nm, N, _ = M.shape
    gm = G.shape[1]
    L = np.zeros((nm, 3 * gm, N))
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
    return L


@njit(cache=True)
def pack(M, G, n_guards, resets, cond_rows, omegas, n, rule_ptr, rule_guard,
         rule_direction, rule_target, cond_ptr, cond_strict, want, rho, h_max):
    """Everything the event loop needs for one parameter set, as a tuple.

    ``rho[m]`` is the spectral radius of mode ``m``'s physical block; the
    forcing's frequencies bound the step too. ``h_max`` (``inf``: none) caps it.
    """
    nm, N, _ = M.shape
    L = ladders(M, G, n_guards)
    w = 0.0
    for j in range(omegas.shape[0]):
        w = max(w, abs(omegas[j]))
    H = np.empty(nm)
    xmax = 0.0
    for i in range(nm):
        beta = balanced_norm(M[i])
        r = max(w, rho[i])
        h = np.inf
        if r > 0:
            h = THETA / r
        if beta > 0:
            h = min(h, BALANCED / beta)
        h = min(h, h_max)
        if not np.isfinite(h):
            h = 1.0  # no flow at all: any step is exact
        H[i] = h
        xmax = max(xmax, beta * h)
    K = terms(xmax)
    T = np.empty((nm, K, N, N))
    PHI = np.empty((nm, N, N))
    READY = np.zeros(nm, dtype=np.bool_)
    return (M, H, PHI, T, L, n_guards, rule_ptr, rule_guard, rule_direction, rule_target,
            resets, cond_ptr, cond_rows, cond_strict, want, G, omegas, n, READY)


@njit(cache=True)
def prepare_mode(pm, m):
    """Mode ``m``'s series ``T_k = M^k / k!`` and step propagator ``PHI = expm(M h)``."""
    M, H, PHI, T, READY = pm[0], pm[1], pm[2], pm[3], pm[18]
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
    expm_taylor_into(Tm, H[m], PHI[m])
    READY[m] = True


@njit(cache=True)
def propagate(PHI, T, h, z, tau, out):
    """``out = expm(M tau) z``: whole steps with ``PHI = expm(M h)``, then the series."""
    N = z.shape[0]
    k = int(np.floor(tau / h))
    r = tau - k * h
    if r < 0.0:
        k -= 1
        r += h
    w = z.copy()
    tmp = np.empty(N)
    for _ in range(k):
        matvec(PHI, w, tmp)
        copy_into(w, tmp)
    if r > 0.0:
        E = np.empty((N, N))
        expm_taylor_into(T, r, E)
        matvec(E, w, out)
    else:
        copy_into(out, w)


@njit(cache=True)
def propagate_mat(PHI, T, h, J, tau):
    """``expm(M tau) J`` (a sensitivity along a segment): ``PHI^k`` by repeated squaring."""
    N = PHI.shape[0]
    k = int(np.floor(tau / h))
    r = tau - k * h
    if r < 0.0:
        k -= 1
        r += h
    if r > 0.0:
        E = np.empty((N, N))
        expm_taylor_into(T, r, E)
        J = matmul(E, J)
    base = PHI.copy()
    while k > 0:
        if k & 1:
            J = matmul(base, J)
        k >>= 1
        if k:
            base = matmul(base, base)
    return J
