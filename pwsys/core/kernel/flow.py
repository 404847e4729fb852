"""The exact flow of each mode of one parameter set, as the kernel steps it.

Every mode is ``z' = M z`` on the input-augmented state. Its search step ``h``
is half a radian of its fastest eigenvalue (and of the forcing) and keeps the
balanced ``|M| h`` at most :data:`BALANCED`, so the Taylor series
``expm(M tau) = sum_k M^k tau^k / k!`` is exact to rounding for ``tau <= h``
with :func:`terms` terms. :func:`steps` derives the steps and guard ladders of
every parameter set at once; a mode's series and step propagator ``PHI = expm(M h)`` are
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
def ladders(M, G, n_guards, L):
    """Per mode the guard rows and their first two time derivatives, ``[G; G M; G M^2]``,
    into ``L`` (zero beyond a mode's guards)."""
    nm, N, _ = M.shape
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


@njit(cache=True)
def steps(M, G, n_guards, omegas, rho, h_max):
    """Per parameter set ``k`` (leading axis) and mode: the guard ladders ``L[k]``
    (:func:`ladders`), the search step ``H[k, m]`` and the series terms ``terms[k]``.

    ``rho[k, m]`` is the spectral radius of mode ``m``'s physical block; the
    forcing's frequencies bound the step too. ``h_max`` (``inf``: none) caps it.
    Made once for all the sets of a model (a sweep's chunk); :func:`pwsys.core.kernel.
    pack_of` gathers one set's part with its work arrays. A set whose flow is not finite
    (an invalid set of a batch, never run) gets NaN steps.
    """
    K, nm, N, _ = M.shape
    L = np.zeros((K, nm, 3 * G.shape[2], N))
    H = np.full((K, nm), np.nan)
    n_terms = np.full(K, 8, dtype=np.int64)
    for k in range(K):
        finite = True
        for v in M[k].flat:
            if not np.isfinite(v):
                finite = False
        if not finite:
            continue
        ladders(M[k], G[k], n_guards, L[k])
        w = 0.0
        for j in range(omegas.shape[1]):
            w = max(w, abs(omegas[k, j]))
        xmax = 0.0
        for i in range(nm):
            beta = balanced_norm(M[k, i])
            r = max(w, rho[k, i])
            h = np.inf
            if r > 0:
                h = THETA / r
            if beta > 0:
                h = min(h, BALANCED / beta)
            h = min(h, h_max)
            if not np.isfinite(h):
                h = 1.0  # no flow at all: any step is exact
            H[k, i] = h
            xmax = max(xmax, beta * h)
        n_terms[k] = terms(xmax)
    return L, H, n_terms


@njit(cache=True)
def pack_set(sets, shared, k):
    """Parameter set ``k``'s kernel tuple (:func:`pwsys.core.kernel.pack_of`) from the
    arrays of every set, ``sets`` = ``(M, H, L, n_terms, resets, cond_rows, guards,
    omegas)``, and the structure's, ``shared`` = ``(n_guards, rule_ptr, rule_guard,
    rule_direction, rule_target, cond_ptr, cond_strict, want, n, required, stubs)``
    (:func:`pwsys.core.kernel.set_arrays`), with new work arrays."""
    M, H, L, n_terms, resets, cond_rows, guards, omegas = sets
    (n_guards, rule_ptr, rule_guard, rule_direction, rule_target, cond_ptr, cond_strict,
     want, n, required, stubs) = shared
    nm, N = M.shape[1], M.shape[2]
    return (M[k], H[k], np.empty((nm, N, N)), np.empty((nm, n_terms[k], N, N)), L[k],
            n_guards, rule_ptr, rule_guard, rule_direction, rule_target, resets[k], cond_ptr,
            cond_rows[k], cond_strict, want, guards[k], omegas[k], n,
            np.zeros(nm, dtype=np.bool_), required, stubs)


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
