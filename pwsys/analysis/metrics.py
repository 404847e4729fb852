"""Exact metrics of a piece of trajectory: max, min, mean, rms, time per mode.

Built on the trajectory's segments (``z(t) = expm(M (t - t0)) z0`` on each),
so nothing depends on an output sampling grid. Each segment is cut into
sub-intervals of at most half a radian of its mode's fastest eigenvalue
(and within the reach of its Taylor series, ``ModeInfo.series_reach``); on
such a sub-interval every signal is an entire function whose Legendre
coefficients decay like ``(rho delta / 4)^j / j!`` (``2 rho`` for a quadratic
output), so

* the states at the start, the :data:`NODES` Gauss-Legendre nodes and the end
  of every sub-interval come from the Taylor series of the exact flow
  (:class:`pwsys.core.flow.Series`): one product per mode for the propagators
  of all its segments, the sub-interval starts by doubling (``z_{j+d} =
  expm(M d delta) z_j``, each start at most ``log2`` products from the
  segment's), and one product for all the points;
* mean and rms are Gauss-Legendre sums over the nodes: exact to rounding for
  affine outputs (``y^2`` has exponents up to ``2 rho``) and for quadratic
  ones (energy, power: up to ``4 rho``), which the former Simpson rule was not;
* max and min: a sub-interval is polished only if it may hold a value above
  the best sample of the whole interval. Between two neighbouring samples (the
  ends are samples: left limits at events, where an output may jump) a signal
  exceeds the larger one by at most ``h^2/8 max|y''|``, and ``|y''|`` is
  bounded by the interpolant's Legendre coefficients (``|P_k''| <= P_k''(1)``
  on ``[-1, 1]``), plus the last two coefficients as a margin for what lies
  beyond the interpolant's degree; a sub-interval whose best sample plus that
  bound is not above the overall best cannot change the result (a signal
  constant there has no candidate at all). The candidates are polished on the
  degree ``NODES-1`` interpolant of the node values (Newton on its
  derivative), and the state at the polished instant is evaluated exactly
  (affine signals) or, when the interpolant resolves the signal, the
  interpolant's value is taken (non-affine); where the interpolant does not
  resolve a signal (a kink: ``abs``, ``min``) the bound says nothing: there the
  former rule holds, those of the :data:`CANDIDATES` sub-intervals with the best
  samples (per signal and side) that are unresolved get a bounded scalar search
  on the exact flow.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections.abc import Callable
from dataclasses import dataclass
from itertools import accumulate

import numpy as np
import scipy.linalg
from numpy.polynomial import legendre as leg
from scipy.optimize import minimize_scalar

from ..core.flow import Series, mode_info
from ..core.model import HybridModel
from ..core.trajectory import Segment

NODES = 16  # Gauss-Legendre nodes per sub-interval
CANDIDATES = 4  # best sub-intervals polished per signal and side where a kink may be
NEWTON = 4  # Newton steps on the interpolant, from the best of FINE grid points (quadratic)
FINE = 129
RESOLVED = 1e-12  # last Legendre coefficients below this (relative): the signal is smooth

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
# Sample points of a sub-interval as fractions of its length: start, nodes, end.
_SAMPLES = np.concatenate([[0.0], 0.5 * (_X + 1.0), [1.0]])
POINTS = NODES + 2
# The largest excess of a sub-interval's maximum over its samples, per Legendre
# coefficient of the interpolant: h^2/8 P_k''(1), h the widest gap between samples
# in x (|P_k''| <= P_k''(1) = (k-1) k (k+1) (k+2) / 8 on [-1, 1]).
_GAP = float(np.max(np.diff(np.concatenate([[-1.0], _X, [1.0]]))))
_K = np.arange(NODES, dtype=float)
_CURVATURE = _GAP**2 / 8 * ((_K - 1) * _K * (_K + 1) * (_K + 2) / 8)
# ... plus a margin for the part of y beyond the interpolant's degree: the last two
# coefficients, whose decay (1/j! and faster) bounds what follows them.
_CURVATURE[-2:] += 1.0
# Per fine grid point g: node values -> the Taylor coefficients about x_g of p
# (LOCAL_DEGREE+1 rows), of p' and of -p'' (LOCAL_DEGREE rows each, the last one zero).
_TAYLOR = np.zeros((FINE, 3 * LOCAL_DEGREE + 1, NODES))
_TAYLOR[:, :LOCAL_DEGREE + 1] = _LOCAL
_TAYLOR[:, LOCAL_DEGREE + 1:2 * LOCAL_DEGREE + 1] = _LOCAL[:, 1:] * _M1[:, None]
_TAYLOR[:, 2 * LOCAL_DEGREE + 1:3 * LOCAL_DEGREE] = -_LOCAL[:, 2:] * _M2[:, None]
_U_LO = np.maximum(-_FINE_STEP, -1.0 - _FINE_X)  # Newton stays within a grid step
_U_HI = np.minimum(_FINE_STEP, 1.0 - _FINE_X)  # ... and within the sub-interval
_POW = np.arange(LOCAL_DEGREE + 1, dtype=float)[:, None]
_SIGNS = np.array([1.0, -1.0])  # side 0 maximises y, side 1 maximises -y
_TABLE = "_pwsys_metrics_signals"  # attribute of a HybridModel holding its signal table


@dataclass(frozen=True)
class OutputStats:
    """Steady-state statistics of one signal over an interval."""

    max: float
    min: float
    mean: float
    rms: float

    def as_dict(self) -> dict[str, float]:
        return {"max": self.max, "min": self.min, "mean": self.mean, "rms": self.rms}


@dataclass(frozen=True)
class _SignalTable:
    """States and outputs of a model on ``z``, mode by mode: ``y = rows z`` (affine),
    ``y = z^T Q z`` (quadratic forms) or an expression closure (anything else)."""

    names: list[str]
    rows: np.ndarray  # (n_modes, n_sig, N): affine rows (states: identity), zero otherwise
    affine: np.ndarray  # (n_modes, n_sig) bool
    closure: np.ndarray  # (n_modes, n_sig) bool: neither affine nor a form (may have kinks)
    # Per mode: the signals that are forms and their Q^T side by side, (n_q N, N).
    forms: tuple[tuple[np.ndarray, np.ndarray], ...]
    closures: tuple[tuple[tuple[int, Callable[[np.ndarray], np.ndarray]], ...], ...]


def _signal_table(model: HybridModel) -> _SignalTable:
    """The :class:`_SignalTable` of ``model``, cached on the model.

    The row of an output computed by a function (not affine in the state) is
    zero, whatever placeholder the model holds for it. The cache is kept with
    the model's mode tuple (compared by identity) and the bytes of every mode's
    output rows and quadratic forms, so arrays changed in place are not served stale.
    """
    key = tuple(m.output_rows.tobytes() + b"".join(Q.tobytes() for _, Q in m.output_quads)
                for m in model.modes)
    hit = model.__dict__.get(_TABLE)
    if hit is not None and hit[0] is model.modes and hit[1] == key:
        return hit[2]
    n, N, nm = model.n, model.N, len(model.modes)
    rows = np.zeros((nm, n + len(model.output_names), N))
    rows[:, :n] = np.eye(n, N)
    closure = np.zeros(rows.shape[:2], dtype=bool)
    forms, closures = [], []
    for i, m in enumerate(model.modes):
        rows[i, n:] = m.output_rows
        for k, _ in m.output_funcs:
            rows[i, n + k] = np.nan
            closure[i, n + k] = True
        for k, _ in m.output_quads:
            closure[i, n + k] = False
        idx = np.array([n + k for k, _ in m.output_quads], dtype=np.intp)
        Qt = np.concatenate([Q.T for _, Q in m.output_quads]) if idx.size else np.zeros((0, N))
        forms.append((idx, Qt))
        closures.append(tuple((n + k, fn) for k, fn in m.output_funcs if closure[i, n + k]))
    affine = np.all(np.isfinite(rows), axis=2)
    rows[~affine] = 0.0
    table = _SignalTable(list(model.state_names) + list(model.output_names), rows, affine,
                         closure, tuple(forms), tuple(closures))
    object.__setattr__(model, _TABLE, (model.modes, key, table))
    return table


def _vander_t(x: np.ndarray, count: int) -> np.ndarray:
    """``x[None, :] ** k`` for ``k = 0..count-1``, shape (count, len(x)), by running products.

    Each ``x^k`` is within ``k`` roundings of the power, far below what the
    decaying Taylor and Legendre terms it weights can show; row by row, each
    product is one vectorised multiplication.
    """
    out = np.empty((count, x.shape[0]))
    out[0] = 1.0
    if count > 1:
        out[1:] = x
        np.multiply.accumulate(out, axis=0, out=out)
    return out


def _starts(phi: np.ndarray, z0: np.ndarray, count: int) -> np.ndarray:
    """``phi[i]^j z0[i]`` for ``j = 0..count-1``, shape (k, N, count), by doubling.

    ``z_{j+d} = phi^d z_j`` for ``j < d`` with ``d`` a power of two: ``log2(count)``
    products for every segment at once, and each state at most that many
    products (of squared ``phi``) away from ``z0``.
    """
    k, N = z0.shape
    out = np.empty((k, N, count))
    out[:, :, 0] = z0
    power, done = phi, 1
    while done < count:
        c = min(done, count - done)
        np.matmul(power, out[:, :, :c], out=out[:, :, done:done + c])
        done += c
        if done < count:
            power = power @ power
    return out


@dataclass
class _Subs:
    """Every sub-interval of the clipped segments, grouped by mode."""

    modes: list[int]  # the modes met, in the order of their groups
    cut: list[int]  # group g is sub-intervals cut[g]:cut[g+1]
    series: list[Series]  # the Taylor series of each group's mode
    mode: np.ndarray  # (S,) mode of each sub-interval
    t: np.ndarray  # (S,) start times
    delta: np.ndarray  # (S,) lengths
    Z: np.ndarray  # (POINTS, S, N) states at _SAMPLES (the end: a left limit)
    Y: np.ndarray  # (POINTS, S, n_sig) signals there


def _clip(model: HybridModel, segments: list[Segment], t0: float, t1: float
          ) -> tuple[list[int], list[tuple[int, float, float, np.ndarray, int]]]:
    """The modes met and the segments' parts within ``[t0, t1]``, grouped by mode: group
    (an index into the modes met), start, end, start state, number of sub-intervals."""
    parts: list[tuple[int, float, float, np.ndarray, int]] = []
    reach: dict[int, tuple[int, float]] = {}
    for seg in segments:
        a, b = max(seg.t0, t0), min(seg.t1, t1)
        if b <= a:
            continue
        mode = model.modes[seg.mode]
        if seg.mode not in reach:
            reach[seg.mode] = (len(reach), mode_info(mode).series_reach)
        g, r = reach[seg.mode]
        za = scipy.linalg.expm(mode.M * (a - seg.t0)) @ seg.z0 if a > seg.t0 else seg.z0
        parts.append((g, a, b, za, max(1, math.ceil((b - a) / r * (1 - 1e-12)))))
    parts.sort(key=lambda p: p[0])
    return list(reach), parts


def _subintervals(model: HybridModel, table: _SignalTable, segments: list[Segment],
                  t0: float, t1: float) -> _Subs | None:
    """All sub-intervals of the segments' parts within ``[t0, t1]`` (None: there are none)."""
    modes, parts = _clip(model, segments, t0, t1)
    if not parts:
        return None
    N, n = model.N, model.n
    k = len(parts)
    counts = [p[4] for p in parts]
    a = np.array([p[1] for p in parts])
    b = np.array([p[2] for p in parts])
    n_sub = np.array(counts)
    delta = (b - a) / n_sub
    # expm(M s) at the samples of a sub-interval, for every segment: one product per mode
    sers = [mode_info(model.modes[m]).series for m in modes]
    V = _vander_t((delta[:, None] * _SAMPLES).ravel(), max(s.K for s in sers) + 1)
    E = np.empty((k * POINTS, N * N))
    groups = [p[0] for p in parts]
    seg_cut = [bisect_left(groups, g) for g in range(len(modes) + 1)]
    for g, ser in enumerate(sers):
        r0, r1 = POINTS * seg_cut[g], POINTS * seg_cut[g + 1]
        np.matmul(V[:ser.K + 1, r0:r1].T, ser.P.reshape(ser.K + 1, N * N), out=E[r0:r1])
    E = E.reshape(k, POINTS, N, N)
    J = max(counts)
    Zs = _starts(E[:, -1], np.array([p[3] for p in parts]), J)  # phi = expm(M delta)
    valid = np.arange(J) < n_sub[:, None]  # (k, J): the sub-intervals that exist
    Z = np.matmul(E.reshape(k, POINTS * N, N), Zs).reshape(k, POINTS, N, J
                                                          ).transpose(1, 0, 3, 2)[:, valid]
    T = (a[:, None] + delta[:, None] * (np.arange(J) + _SAMPLES[:, None, None]))[:, valid]
    ends = list(accumulate(counts))
    T[-1, [e - 1 for e in ends]] = b  # each segment's last sample is its end
    # The exact input states (Z is not contiguous here: assign through its own shape).
    Z[:, :, n:] = model.generator.states(T.ravel()).reshape(T.shape + (N - n,))
    cut = [0] + [ends[c - 1] for c in seg_cut[1:]]
    return _Subs(modes, cut, sers, np.repeat(modes, np.diff(cut)), T[0],
                 np.repeat(delta, n_sub), Z, _signals_at(table, modes, cut, Z))


def _signals_at(table: _SignalTable, modes: list[int], cut: list[int], Z: np.ndarray
                ) -> np.ndarray:
    """Every signal at the states ``Z`` (POINTS, S, N), mode group by mode group."""
    N = Z.shape[2]
    Y = np.empty(Z.shape[:2] + (table.rows.shape[1],))
    for g, m in enumerate(modes):
        s0, s1 = cut[g], cut[g + 1]
        Zm = Z[:, s0:s1]
        Y[:, s0:s1] = Zm @ table.rows[m].T
        idx, Qt = table.forms[m]
        if idx.size or table.closures[m]:
            Zt = Zm.reshape(-1, N).T  # (N, points): the long axis last
        if idx.size:
            # z^T Q z for every form at once: (Q^T z) . z, summed over the state.
            q = np.einsum("qnk,nk->qk", (Qt @ Zt).reshape(idx.size, N, -1), Zt)
            Y[:, s0:s1, idx] = q.T.reshape(POINTS, s1 - s0, idx.size)
        for i, fn in table.closures[m]:
            Y[:, s0:s1, i] = np.broadcast_to(fn(Zt), Zt.shape[1]).reshape(POINTS, s1 - s0)
    return Y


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
    table = _signal_table(model)
    subs = _subintervals(model, table, segments, t0, t1)
    if subs is None:
        nan = float("nan")
        return {name: OutputStats(-np.inf, np.inf, nan, nan) for name in table.names}
    # Gauss-Legendre sums of every sub-interval at once: weights 0.5 delta w_i.
    Yn = subs.Y[1:-1].reshape(-1, subs.Y.shape[2])
    Wq = ((0.5 / (t1 - t0)) * _W[:, None] * subs.delta).ravel()
    mean = (Wq @ Yn).tolist()
    ms = (Wq @ (Yn * Yn)).tolist()
    hi, lo = _extremes(model, table, subs)
    return {name: OutputStats(hi[i], lo[i], mean[i], math.sqrt(max(ms[i], 0.0)))
            for i, name in enumerate(table.names)}


def segment_stats_many(items):  # placeholder until the batched version lands
    return [segment_stats(*it) for it in items]


def _candidates(table: _SignalTable, subs: _Subs, C: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The samples' extrema and the sub-intervals that may exceed them.

    Returns the best samples (2, n_sig) (side 0: max of y, side 1: max of -y) and,
    per candidate, its sub-interval, side and signal, sorted by sub-interval.
    """
    Y = subs.Y
    sub_best = np.stack([Y.max(axis=0), -Y.min(axis=0)], axis=1)  # (S, 2, n_sig)
    best = sub_best.max(axis=0)
    # Between neighbouring samples h apart the interpolant p exceeds the larger by at
    # most h^2/8 max|p''| <= h^2/8 sum_k |c_k| P_k''(1), the same bound for y and -y.
    # For an affine or quadratic signal p is y to far below rounding (the coefficients
    # beyond NODES decay like 1/j!), so a sub-interval where best sample + bound is
    # not above the overall best sample holds no value above it: polishing it cannot
    # change the result. (A constant signal has c_k = 0 exactly: no candidate at all.)
    reach = (_CURVATURE @ np.abs(C)).reshape(Y.shape[1:])  # (S, n_sig)
    cand = sub_best + reach[:, None, :] > best
    if any(table.closures[m] for m in subs.modes):
        # A closure (abs, min, ...) may have a kink, where p says nothing about y: on
        # sub-intervals the interpolant does not resolve, the former rule (the
        # CANDIDATES best samples of each signal and side; a bounded search there).
        tail = np.abs(C[-2:]).max(axis=0).reshape(reach.shape)
        unresolved = ~(tail <= RESOLVED * np.abs(Y[1:-1]).max(axis=0))
        unresolved &= table.closure[subs.mode]
        if unresolved.any():
            S = len(sub_best)
            top = np.zeros(sub_best.shape, dtype=bool)
            if CANDIDATES < S:
                rank = np.argpartition(-sub_best, CANDIDATES - 1, axis=0)[:CANDIDATES]
                np.put_along_axis(top, rank, True, axis=0)
            else:
                top[:] = True
            cand = (cand & ~unresolved[:, None, :]) | (top & unresolved[:, None, :])
    j, side, sig = np.nonzero(cand)
    return best, j, side, sig


def _extremes(model: HybridModel, table: _SignalTable, subs: _Subs
              ) -> tuple[list[float], list[float]]:
    """Max and min of every signal: the samples, then the candidate sub-intervals polished."""
    Yn = subs.Y[1:-1]  # (NODES, S, n_sig)
    # Legendre coefficients of every interpolant, from y minus its first node value:
    # the same coefficients but c_0, without the rounding noise of a large offset.
    C = _TO_LEG @ (Yn - Yn[0]).reshape(NODES, -1)  # (NODES, S n_sig)
    best, j, side, sig = _candidates(table, subs, C)
    if j.size:
        best = best.copy()
        np.maximum.at(best, (side, sig), _polished(model, table, subs, C, j, side, sig))
    return best[0].tolist(), (-best[1]).tolist()


def _polished(model: HybridModel, table: _SignalTable, subs: _Subs, C: np.ndarray,
              j: np.ndarray, side: np.ndarray, sig: np.ndarray) -> np.ndarray:
    """``sign * y`` at the maximum of each candidate (sub-interval ``j``, signal ``sig``)."""
    sgn = _SIGNS[side]
    vals = subs.Y[1:-1, j, sig] * sgn  # (NODES, n_c): maximise sign * y
    x, poly = _polish(vals)
    mode_c = subs.mode[j]
    affine = table.affine[mode_c, sig]
    # Exact values at the polished instants: affine signals through the exact state.
    # The candidates are sorted by sub-interval, hence grouped by mode: per mode,
    # sum_k s^k (P[k] z) from the series, all candidates at once.
    s = 0.5 * subs.delta[j] * (x + 1.0)
    N = model.N
    z = subs.Z[0, j].T  # (N, n_c) start states
    Z = np.empty_like(z)
    cut = np.searchsorted(j, subs.cut).tolist()
    for g, ser in enumerate(subs.series):
        c0, c1 = cut[g], cut[g + 1]
        if c1 > c0:
            PZ = (ser.P.reshape(-1, N) @ z[:, c0:c1]).reshape(ser.K + 1, N, c1 - c0)
            Z[:, c0:c1] = np.einsum("knc,kc->nc", PZ, _vander_t(s[c0:c1], ser.K + 1))
    Z[model.n:] = model.generator.states(subs.t[j] + s).T
    exact = sgn * np.einsum("cn,nc->c", table.rows[mode_c, sig], Z)
    if affine.all():
        return exact
    # Non-affine: the interpolant's value where it resolves the signal, else a search.
    tail = np.abs(C[-2:, j * subs.Y.shape[2] + sig]).max(axis=0)
    resolved = tail <= RESOLVED * np.abs(vals).max(axis=0)
    value = np.where(affine, exact, np.where(resolved, poly, -np.inf))
    for c in np.flatnonzero(~affine & ~resolved).tolist():
        k = int(j[c])
        value[c] = _bounded_search(model, int(mode_c[c]), float(subs.t[k]), subs.Z[0, k],
                                   float(subs.delta[k]), int(sig[c]), int(sgn[c]))
    return value


def _polish(vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Maximum of the interpolant of each column of node values: where (x) and how high.

    Start from the best point of a fine grid of the interpolant; then Newton on
    ``p' = 0`` with the interpolant's Taylor polynomial about that point (``|u|``
    at most one grid step), only where the curvature says maximum.
    """
    g_idx = np.argmax(_FINE @ vals, axis=0)
    # Taylor coefficients of p, p' and -p'' about x_g: one product for all.
    A = np.einsum("cmi,ic->mc", _TAYLOR[g_idx], vals)
    T = A[:LOCAL_DEGREE + 1]
    D = A[LOCAL_DEGREE + 1:].reshape(2, LOCAL_DEGREE, -1)
    u_lo, u_hi = _U_LO[g_idx], _U_HI[g_idx]
    u = np.zeros(len(g_idx))
    g1, g2 = D[:, 0]  # at u = 0 the powers of u are 1, 0, 0, ...: no product
    for it in range(NEWTON):
        if it:
            g1, g2 = np.einsum("dmc,mc->dc", D, u ** _POW[:-1])
        # A maximum of sign*y: Newton only where the curvature agrees (-p'' > 0);
        # elsewhere the step is zero, so such a point stays where it is.
        step = np.divide(g1, g2, out=np.zeros_like(g1), where=g2 > 0)
        u = np.minimum(np.maximum(u + step, u_lo), u_hi)
    x = np.minimum(np.maximum(_FINE_X[g_idx] + u, -1.0), 1.0)
    poly = np.einsum("mc,mc->c", T, u ** _POW)
    return x, poly


def _bounded_search(model: HybridModel, m: int, t: float, z: np.ndarray, delta: float,
                    i: int, sign: int) -> float:
    """``sign * y_i`` maximised on ``[t, t + delta]`` (start state ``z``, mode ``m``) by a
    bounded scalar search (non-smooth y)."""
    mode = model.modes[m]
    ser = mode_info(mode).series
    V = ser.vectors(z)
    n = model.n

    def signal(s: float) -> float:
        zs = ser.powers(s) @ V
        zs[n:] = model.generator.state(t + s)
        y = zs[i] if i < n else mode.outputs(zs[None, :])[0, i - n]
        return float(sign * y)

    res = minimize_scalar(lambda s: -signal(s), bounds=(0.0, delta), method="bounded",
                          options={"xatol": 1e-13 * max(1.0, abs(t + delta))})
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
