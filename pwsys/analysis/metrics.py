"""Exact metrics of a piece of trajectory: max, min, mean, rms, time per mode.

Built on the trajectory's segments (``z(t) = expm(M (t - t0)) z0`` on each),
so nothing depends on an output sampling grid. Each segment is cut into
sub-intervals of at most half a radian of its mode's fastest eigenvalue
(and within the reach of its Taylor series, ``ModeInfo.series_reach``); on
such a sub-interval every signal is an entire function whose Legendre
coefficients decay like ``(rho delta / 4)^j / j!`` (``2 rho`` for a quadratic
output), so

* the states at :data:`NODES` Gauss-Legendre nodes per sub-interval come from
  the Taylor series of the exact flow (:class:`pwsys.core.flow.Series`), one
  matrix product for all nodes;
* mean and rms are Gauss-Legendre sums over the nodes: exact to rounding for
  affine outputs (``y^2`` has exponents up to ``2 rho``) and for quadratic
  ones (energy, power: up to ``4 rho``), which the former Simpson rule was not;
* max and min: the best sub-intervals of each signal are polished on the
  degree ``NODES-1`` interpolant of the node values (Newton on its
  derivative), and the state at the polished instant is evaluated exactly
  (affine signals) or, when the interpolant resolves the signal, the
  interpolant's value is taken (non-affine); a signal the interpolant does
  not resolve (a kink: ``abs``, ``min``) falls back to a bounded scalar
  search on the exact flow. Both ends of each segment (left limits at
  events: an output may jump there) are among the samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.polynomial import legendre as leg
from scipy.optimize import minimize_scalar

from ..core.flow import mode_info
from ..core.model import HybridModel
from ..core.trajectory import Segment

NODES = 16  # Gauss-Legendre nodes per sub-interval
CANDIDATES = 4  # best sub-intervals polished, per signal and side
NEWTON = 4  # Newton steps on the interpolant, from the best of FINE grid points (quadratic)
FINE = 129
RESOLVED = 1e-12  # last Legendre coefficients below this (relative): the signal is smooth
_POWER_CHUNK = 32

_X, _W = leg.leggauss(NODES)
# Legendre coefficients of the interpolant from node values (discrete orthogonality).
_TO_LEG = ((2 * np.arange(NODES) + 1) / 2)[:, None] * (leg.legvander(_X, NODES - 1).T * _W)
_FINE_X = np.linspace(-1.0, 1.0, FINE)
_FINE = leg.legvander(_FINE_X, NODES - 1) @ _TO_LEG  # node values -> values on the fine grid
_FINE_STEP = 2.0 / (FINE - 1)
LOCAL_DEGREE = 8  # Taylor degree of the interpolant about a fine grid point (|u| <= 1/64)
# _LOCAL[g, m]: node values -> p^(m)(x_g) / m! at fine grid point g.
_LOCAL = np.stack([leg.legvander(_FINE_X, NODES - 1 - m) @ leg.legder(_TO_LEG, m, axis=0)
                   / math.factorial(m) for m in range(LOCAL_DEGREE + 1)], axis=1)
_MPOW = np.arange(LOCAL_DEGREE + 1, dtype=float)
_M1 = _MPOW[1:]
_M2 = _MPOW[2:] * (_MPOW[2:] - 1)


@dataclass(frozen=True)
class OutputStats:
    """Steady-state statistics of one signal over an interval."""

    max: float
    min: float
    mean: float
    rms: float

    def as_dict(self) -> dict[str, float]:
        return {"max": self.max, "min": self.min, "mean": self.mean, "rms": self.rms}


def _signals(model: HybridModel) -> tuple[list[str], list[np.ndarray]]:
    """Names and per-mode rows (n_sig, N) of states and outputs.

    The row of an output computed by a function (not affine in the state) is
    NaN, whatever placeholder the model holds for it.
    """
    n, N = model.n, model.N
    eye = np.eye(n, N)
    names = list(model.state_names) + list(model.output_names)
    rows = []
    for m in model.modes:
        H = np.vstack([eye, m.output_rows])
        for k, _ in m.output_funcs:
            H[n + k] = np.nan
        rows.append(H)
    return names, rows


def _vander(x: np.ndarray, count: int) -> np.ndarray:
    """``x[:, None] ** k`` for ``k = 0..count-1`` by running products.

    A third of the cost of elementwise powers; each ``x^k`` is within ``k``
    roundings of the power, far below what the decaying Taylor and Legendre
    terms it weights can show.
    """
    out = np.empty((x.shape[0], count))
    out[:, 0] = 1.0
    if count > 1:
        out[:, 1:] = x[:, None]
        np.multiply.accumulate(out, axis=1, out=out)
    return out


def _chain(phi: np.ndarray, z: np.ndarray, count: int) -> np.ndarray:
    """``phi^k z`` for ``k = 0..count``, shape (count+1, N); blocks of exact powers."""
    out = np.empty((count + 1, z.shape[0]))
    out[0] = z
    if count <= 8:
        for k in range(count):
            out[k + 1] = phi @ out[k]
        return out
    B = min(_POWER_CHUNK, count)
    pw = np.empty((B,) + phi.shape)
    pw[0] = phi
    for k in range(1, B):
        pw[k] = phi @ pw[k - 1]
    for start in range(0, count, B):
        c = min(B, count - start)
        out[start + 1:start + 1 + c] = pw[:c] @ out[start]
    return out


@dataclass
class _Piece:
    """One clipped segment cut into sub-intervals."""

    mode: int
    starts: np.ndarray  # (n_sub+1,) sub-interval ends in time
    delta: float
    z_starts: np.ndarray  # (n_sub+1, N) states at the sub-interval ends
    z_nodes: np.ndarray  # (n_sub, NODES, N)


def segment_stats(model: HybridModel, segments: list[Segment], t0: float, t1: float
                  ) -> dict[str, OutputStats]:
    """Max, min, mean and rms of every state and output over ``[t0, t1]``.

    ``segments`` must cover ``[t0, t1]`` (pieces outside are clipped).

    Parameters
    ----------
    model : HybridModel
        The model the segments belong to.
    segments : list of Segment
        Exact flow pieces (``Trajectory.segments``).
    t0, t1 : float
        The interval (e.g. one period of an orbit).

    Returns
    -------
    dict of OutputStats
        By state or output name.
    """
    names, rows = _signals(model)
    n_sig = len(names)
    n = model.n
    # Clip the segments; the sub-interval propagators of all segments of one mode
    # come from one product (series powers times the stacked P[k]).
    clipped: dict[int, list[tuple[int, float, float, np.ndarray, int, float]]] = {}
    order = 0
    for seg in segments:
        a, b = max(seg.t0, t0), min(seg.t1, t1)
        if b <= a:
            continue
        mode = model.modes[seg.mode]
        info = mode_info(mode)
        za = scipy.linalg.expm(mode.M * (a - seg.t0)) @ seg.z0 if a > seg.t0 else seg.z0
        tau = b - a
        n_sub = max(1, int(np.ceil(tau / info.series_reach * (1 - 1e-12))))
        clipped.setdefault(seg.mode, []).append((order, a, b, za, n_sub, tau / n_sub))
        order += 1
    N = model.N
    found: list[tuple[int, _Piece]] = []
    for m, segs in clipped.items():
        ser = mode_info(model.modes[m]).series
        deltas = np.array([sg[5] for sg in segs])
        offsets = np.empty((len(segs), NODES + 1))
        offsets[:, :NODES] = (0.5 * deltas)[:, None] * (_X + 1.0)
        offsets[:, NODES] = deltas
        # expm(M s) at the nodes and at the sub-interval end, for every segment
        E = (_vander(offsets.ravel(), ser.K + 1) @ ser.P.reshape(ser.K + 1, N * N)
             ).reshape(len(segs), NODES + 1, N, N)
        for (k, a, b, za, n_sub, delta), Ek in zip(segs, E, strict=True):
            starts = a + delta * np.arange(n_sub + 1)
            starts[-1] = b
            Zs = _chain(Ek[-1], za, n_sub)
            Zn = np.matmul(Ek[:-1], Zs[:-1].T).transpose(2, 0, 1)  # (n_sub, NODES, N)
            found.append((k, _Piece(m, starts, delta, Zs, Zn)))
    pieces = [p for _, p in sorted(found, key=lambda kp: kp[0])]  # in time order
    if not pieces:
        nan = float("nan")
        return {name: OutputStats(-np.inf, np.inf, nan, nan) for name in names}
    # All signals at all points, one output evaluation per mode.
    Yn_parts: list[np.ndarray] = [np.empty(0)] * len(pieces)
    Ye_parts: list[np.ndarray] = [np.empty(0)] * len(pieces)
    for m in sorted({p.mode for p in pieces}):
        mine = [k for k, p in enumerate(pieces) if p.mode == m]
        Zs_all, ts_all = [], []
        for k in mine:
            p = pieces[k]
            tn = (p.starts[:-1, None] + 0.5 * p.delta * (_X + 1.0)).ravel()
            Zs_all += [p.z_nodes.reshape(-1, model.N), p.z_starts]
            ts_all += [tn, p.starts]
        Z = np.vstack(Zs_all)
        Z[:, n:] = model.generator.states(np.concatenate(ts_all))
        Y = np.hstack([Z[:, :n], model.modes[m].outputs_by_forms(Z)])
        at = 0
        for k in mine:
            p = pieces[k]
            n_sub = len(p.starts) - 1
            Yn_parts[k] = Y[at:at + n_sub * NODES].reshape(n_sub, NODES, n_sig)
            at += n_sub * NODES
            Ye_parts[k] = Y[at:at + n_sub + 1]
            at += n_sub + 1
    Yn = np.concatenate(Yn_parts)  # (S, NODES, n_sig) over all sub-intervals
    # Gauss-Legendre sums of every sub-interval at once: weights 0.5 delta w_i.
    weights = np.concatenate([np.full(len(p.starts) - 1, 0.5 * p.delta) for p in pieces])
    Wq = (weights[:, None] * _W).ravel()
    Yflat = Yn.reshape(-1, n_sig)
    integral = Wq @ Yflat
    integral_sq = Wq @ (Yflat * Yflat)
    left = np.concatenate([ye[:-1] for ye in Ye_parts])  # (S, n_sig) sub-interval starts
    right = np.concatenate([ye[1:] for ye in Ye_parts])  # ... and ends (left limits)
    owner = np.concatenate([np.full(len(ye) - 1, k) for k, ye in enumerate(Ye_parts)])
    local = np.concatenate([np.arange(len(ye) - 1) for ye in Ye_parts])
    span = t1 - t0
    hi, lo = _extremes(model, rows, pieces, Yn, left, right, owner, local)
    out = {}
    for i, name in enumerate(names):
        mean = integral[i] / span
        rms = float(np.sqrt(max(integral_sq[i] / span, 0.0)))
        out[name] = OutputStats(float(hi[i]), float(lo[i]), float(mean), rms)
    return out


def _extremes(model: HybridModel, rows: list[np.ndarray], pieces: list[_Piece],
              Yn: np.ndarray, left: np.ndarray, right: np.ndarray, owner: np.ndarray,
              local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Max and min of every signal: the samples, then the best sub-intervals polished."""
    S, _, n_sig = Yn.shape
    C = min(CANDIDATES, S)
    # Both sides at once: maximise y (first half) and -y (second half).
    sub_best = np.maximum(np.stack([Yn.max(axis=1), -Yn.min(axis=1)]),
                          np.maximum(np.stack([left, -left]), np.stack([right, -right])))
    best = sub_best.max(axis=1)  # (2, n_sig) the sampled extrema (ends included)
    if C < S:
        cand = np.argpartition(-sub_best, C - 1, axis=1)[:, :C]  # (2, C, n_sig)
    else:
        cand = np.broadcast_to(np.arange(S)[None, :, None], (2, S, n_sig))
    j = cand.ravel()  # sub-interval of each candidate
    sig = np.tile(np.arange(n_sig), 2 * C)
    sgn = np.repeat(np.array([1.0, -1.0]), C * n_sig)
    vals = sgn[:, None] * Yn[j, :, sig]  # (n_c, NODES): maximise sign * y
    # Start from the best point of a fine grid of the interpolant; then Newton on p' = 0
    # with the interpolant's Taylor polynomial about that point (|u| <= one grid step).
    g_idx = np.argmax(vals @ _FINE.T, axis=1)
    T = np.einsum("cmi,ci->cm", _LOCAL[g_idx], vals)  # p^(m)(x_g) / m!
    T1 = T[:, 1:] * _M1
    T2 = T[:, 2:] * _M2
    u = np.zeros(len(j))
    x_g = _FINE_X[g_idx]
    u_lo = np.maximum(-_FINE_STEP, -1.0 - x_g)  # stay within the sub-interval
    u_hi = np.minimum(_FINE_STEP, 1.0 - x_g)
    active = np.ones(len(j), dtype=bool)
    for _ in range(NEWTON):
        U = _vander(u, LOCAL_DEGREE)
        g1 = np.einsum("cm,cm->c", T1, U)
        g2 = np.einsum("cm,cm->c", T2, U[:, :-1])
        active &= g2 < 0  # a maximum of sign*y: Newton only where the curvature agrees
        if not active.any():
            break
        step = np.where(active, -g1 / np.where(active, g2, 1.0), 0.0)
        u_new = np.clip(u + step, u_lo, u_hi)
        active &= np.abs(u_new - u) > 1e-16
        u = u_new
    x = np.clip(x_g + u, -1.0, 1.0)
    poly = np.einsum("cm,cm->c", T, _vander(u, LOCAL_DEGREE + 1))
    tail = np.max(np.abs(_TO_LEG[-2:] @ vals.T), axis=0)
    resolved = tail <= RESOLVED * np.max(np.abs(vals), axis=1)
    # Exact values at the polished instants: affine signals through the exact state.
    n = model.n
    # All candidates of one mode at once: expm(M s) from the series as one product
    # (powers of s times the stacked P[k]), then each applied to its start state.
    N = model.N
    sub_mode = np.concatenate([np.full(len(p.starts) - 1, p.mode) for p in pieces])
    sub_delta = np.concatenate([np.full(len(p.starts) - 1, p.delta) for p in pieces])
    sub_t = np.concatenate([p.starts[:-1] for p in pieces])
    sub_z = np.concatenate([p.z_starts[:-1] for p in pieces])
    mode_c = sub_mode[j]
    s = 0.5 * sub_delta[j] * (x + 1.0)
    Z = np.empty((len(j), N))
    for m in np.unique(mode_c).tolist():
        sel = np.flatnonzero(mode_c == m)
        ser = mode_info(model.modes[m]).series
        E = (_vander(s[sel], ser.K + 1) @ ser.P.reshape(ser.K + 1, N * N)).reshape(len(sel), N, N)
        Z[sel] = np.matmul(E, sub_z[j[sel], :, None])[:, :, 0]
    Z[:, n:] = model.generator.states(sub_t[j] + s)
    Hs = np.stack(rows)[mode_c, sig]
    affine = np.all(np.isfinite(Hs), axis=1)
    exact = sgn * np.einsum("cn,cn->c", np.where(affine[:, None], Hs, 0.0), Z)
    value = np.where(affine, exact, np.where(resolved, poly, -np.inf))
    for c in np.flatnonzero(~affine & ~resolved).tolist():
        value[c] = _bounded_search(model, pieces[owner[j[c]]], int(local[j[c]]), int(sig[c]),
                                   int(sgn[c]))
    polished = value.reshape(2, C, n_sig).max(axis=1)  # candidates: side, rank, signal
    out = np.maximum(best, polished)
    return out[0], -out[1]


def _bounded_search(model: HybridModel, p: _Piece, jl: int, i: int, sign: int) -> float:
    """``sign * y_i`` maximised on one sub-interval by a bounded scalar search (non-smooth y)."""
    mode = model.modes[p.mode]
    ser = mode_info(mode).series
    V = ser.vectors(p.z_starts[jl])
    n = model.n

    def signal(s: float) -> float:
        z = ser.powers(s) @ V
        z[n:] = model.generator.state(p.starts[jl] + s)
        y = z[i] if i < n else mode.outputs(z[None, :])[0, i - n]
        return float(sign * y)

    res = minimize_scalar(lambda s: -signal(s), bounds=(0.0, p.delta), method="bounded",
                          options={"xatol": 1e-13 * max(1.0, abs(p.starts[jl + 1]))})
    return -float(res.fun)


def mode_fractions(model: HybridModel, segments: list[Segment], t0: float, t1: float
                   ) -> dict[str, float]:
    """Fraction of ``[t0, t1]`` spent in each mode."""
    share = dict.fromkeys(model.mode_names, 0.0)
    for seg in segments:
        a, b = max(seg.t0, t0), min(seg.t1, t1)
        if b > a:
            share[model.mode_names[seg.mode]] += (b - a) / (t1 - t0)
    return share
