"""States and signals at given times, from a run's segments.

A segment is the exact flow ``z(t) = expm(M (t - t_a)) z_a`` of one mode on
``[t_a, t_b)``. Its samples are taken on the search's own grid: whole steps with
the mode's step propagator, then the Taylor series of the flow about the step
start, so a sample next to an event agrees with the event's state to rounding.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .flow import prepare_mode
from .linalg import copy_into, dot, generator_state, horner_vec, matvec, quad, taylor

AFFINE, QUADRATIC, GENERAL = 0, 1, 2


@njit(cache=True)
def sample_states(pm, seg_t, seg_mode, seg_z, n_seg, t_out, i0, Z):
    """States at ``t_out[i0:]`` that fall in the segments (``[t_a, t_b)`` each) into ``Z``.

    Returns the index of the first sample time not covered (times are sorted).
    """
    M, H, PHI, T, OMEGAS, n = pm[0], pm[1], pm[2], pm[3], pm[16], pm[17]
    N = M.shape[1]
    i = i0
    n_t = t_out.shape[0]
    zj = np.empty(N)
    tmp = np.empty(N)
    for k in range(n_seg):
        a, b = seg_t[k, 0], seg_t[k, 1]
        if i >= n_t:
            break
        if t_out[i] >= b:
            continue
        m = seg_mode[k]
        prepare_mode(pm, m)
        h = H[m]
        V = np.empty((T.shape[1], N))
        for q in range(N):
            zj[q] = seg_z[k, q]
        j = 0
        have_v = False
        while i < n_t and t_out[i] < b:
            tau = t_out[i] - a
            if tau < 0.0:
                tau = 0.0
            steps = int(np.floor(tau / h))
            while j < steps:
                matvec(PHI[m], zj, tmp)
                copy_into(zj, tmp)
                j += 1
                have_v = False
            r = tau - j * h
            if r == 0.0:
                for q in range(N):
                    Z[i, q] = zj[q]
            else:
                if not have_v:
                    taylor(M[m], zj, V)
                    have_v = True
                horner_vec(V, r, Z[i])
            generator_state(OMEGAS, t_out[i], Z[i], n)
            i += 1
    return i


@njit(cache=True)
def signal_values(rows, quads, kind, m, Z, Y):
    """Every affine or quadratic signal of mode ``m`` at the states ``Z`` into ``Y``
    (general signals are left as they are: the caller evaluates them)."""
    n_sig = kind.shape[1]
    for i in range(Z.shape[0]):
        z = Z[i]
        for s in range(n_sig):
            if kind[m, s] == AFFINE:
                Y[i, s] = dot(rows[m, s], z)
            elif kind[m, s] == QUADRATIC:
                Y[i, s] = quad(quads[m, s], z)
