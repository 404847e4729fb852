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
  segment's), and one product per segment for its points;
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
  on the exact flow. A quadratic form has no kink: where the rounding of its
  terms leaves its interpolant "unresolved", its exact value at the polished
  instant is taken.

:func:`segment_stats_many` does this for many pieces of trajectory in one pass
(a sweep's chunk: one compiled model at many parameter values), so that the
fixed cost of the numpy calls, most of a single call's time, is paid once. The
sub-intervals of all items are grouped by (item, mode), item by item; each
group has its own series and signal matrices (one product per group where the
matrices differ), the input states use each sample's item's frequencies, and
whatever is per item -- the sums of mean and rms, the best sample a
sub-interval must beat, the kink rule's best sub-intervals -- is reduced over
that item's contiguous block of sub-intervals. :func:`segment_stats` is the
same code with one item.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.polynomial import legendre as leg
from scipy.optimize import minimize_scalar

from ..core.engine import _single_threaded
from ..core.flow import ModeInfo, Series, mode_info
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
_FINE_T = np.ascontiguousarray(_FINE.T)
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
_U_LO = np.maximum(-_FINE_STEP, -1.0 - _FINE_X)  # Newton stays within a grid step
_U_HI = np.minimum(_FINE_STEP, 1.0 - _FINE_X)  # ... and within the sub-interval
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
    forms: tuple[np.ndarray, ...]  # per mode: the signals that are quadratic forms
    # (n_modes, N, n_sig + n_f N): per mode rows^T, then the Q of each form side by side
    # (zero beyond the mode's forms; n_f the most forms of a mode), so that one product
    # z^T lifted gives the affine signals and every z^T Q.
    lifted: np.ndarray
    # The modes (None: all) whose forms are the signals idx, per distinct set of forms.
    form_sets: tuple[tuple[np.ndarray, tuple[int, ...] | None], ...]
    closures: tuple[tuple[tuple[int, Callable[[np.ndarray], np.ndarray]], ...], ...]
    n: int  # states (the first n signals)
    # What tables must share to be batched: the state count, the shapes, the names and
    # which signal is affine, a form or a closure in which mode (not the numbers).
    layout: tuple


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
        forms.append(np.array([n + k for k, _ in m.output_quads], dtype=np.intp))
        closures.append(tuple((n + k, fn) for k, fn in m.output_funcs if closure[i, n + k]))
    affine = np.all(np.isfinite(rows), axis=2)
    rows[~affine] = 0.0
    n_sig = rows.shape[1]
    lifted = np.zeros((nm, N, n_sig + max(map(len, forms)) * N))
    lifted[:, :, :n_sig] = rows.transpose(0, 2, 1)
    for i, m in enumerate(model.modes):
        for f, (_, Q) in enumerate(m.output_quads):
            lifted[i, :, n_sig + f * N:n_sig + (f + 1) * N] = Q
    names = list(model.state_names) + list(model.output_names)
    layout = (n, lifted.shape, tuple(names), affine.tobytes(), closure.tobytes(),
              tuple(idx.tobytes() for idx in forms))
    table = _SignalTable(names, rows, affine, closure, tuple(forms), lifted,
                         _form_sets(forms), tuple(closures), n, layout)
    object.__setattr__(model, _TABLE, (model.modes, key, table))
    return table


def _form_sets(forms: list[np.ndarray]) -> tuple[tuple[np.ndarray, tuple[int, ...] | None], ...]:
    """The distinct sets of forms of the modes and the modes that have each (None: every
    mode, the usual case: one placing for all sub-intervals)."""
    if all(np.array_equal(f, forms[0]) for f in forms):
        return ((forms[0], None),) if forms[0].size else ()
    sets: dict[bytes, list[int]] = {}
    for m, f in enumerate(forms):
        if f.size:
            sets.setdefault(f.tobytes(), []).append(m)
    return tuple((forms[ms[0]], tuple(ms)) for ms in sets.values())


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


def _flows(series: list[Series], cut: list[int], V: np.ndarray) -> np.ndarray:
    """``expm(M s)`` at every column of ``V`` (the powers of ``s``, at least as many rows as
    the longest series), flattened: shape (columns, N N).

    Columns ``cut[g]:cut[g+1]`` belong to group ``g``, whose mode's series is
    ``series[g]``: one product per group, each with the rows of its own degree.
    """
    N = series[0].P.shape[1]
    E = np.empty((V.shape[1], N * N))
    for g, ser in enumerate(series):
        c0, c1 = cut[g], cut[g + 1]
        if c1 > c0:
            np.matmul(V[:ser.K + 1, c0:c1].T, ser.P.reshape(ser.K + 1, N * N), out=E[c0:c1])
    return E


def _inputs(omegas: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Generator states ``[1, sin w1 t, cos w1 t, ...]`` at times ``t`` whose frequencies
    differ from time to time: ``omegas`` broadcast to ``t.shape + (q,)``.

    The same products and functions as ``InputGenerator.states``, so each value is
    the same to the bit; shape ``t.shape + (1 + 2 q,)``.
    """
    ph = t[..., None] * omegas
    w = np.empty(ph.shape[:-1] + (1 + 2 * ph.shape[-1],))
    w[..., 0] = 1.0
    w[..., 1::2] = np.sin(ph)
    w[..., 2::2] = np.cos(ph)
    return w


@dataclass
class _Batch:
    """Items of one :func:`segment_stats_many` call whose signal tables share a layout
    (in practice: one compiled model at several parameter values)."""

    models: list[HybridModel]
    tables: list[_SignalTable]
    rows: np.ndarray  # (I, n_modes, n_sig, N): every item's affine rows
    omegas: np.ndarray  # (I, q): every item's input frequencies

    @classmethod
    def of(cls, models: list[HybridModel], tables: list[_SignalTable]) -> _Batch:
        if len(models) == 1:  # a view is enough (segment_stats: one item)
            om = np.asarray(models[0].generator.omegas, dtype=float)
            return cls(models, tables, tables[0].rows[None], om[None])
        return cls(models, tables, np.stack([t.rows for t in tables]),
                   np.stack([np.asarray(m.generator.omegas, dtype=float) for m in models]))

    @property
    def kind(self) -> _SignalTable:
        """Which signal is affine, a form or a closure: the same for every item."""
        return self.tables[0]


@dataclass
class _Subs:
    """Every sub-interval of the clipped segments of a batch, grouped by (item, mode):
    item by item and, within an item, by the modes it meets."""

    group_item: list[int]  # the item of each group
    group_mode: list[int]  # the mode of each group
    cut: list[int]  # group g is sub-intervals cut[g]:cut[g+1]
    series: list[Series]  # the Taylor series of each group's mode (of its item's model)
    first: np.ndarray  # (I+1,) item i is sub-intervals first[i]:first[i+1]
    item: np.ndarray  # (S,) item of each sub-interval
    mode: np.ndarray  # (S,) mode of each sub-interval
    t: np.ndarray  # (S,) start times
    delta: np.ndarray  # (S,) lengths
    Z: np.ndarray  # (POINTS, S, N) states at _SAMPLES (the end: a left limit)
    Y: np.ndarray  # (POINTS, S, n_sig) signals there


_Item = tuple[HybridModel, list[Segment], float, float]  # model, segments, t0, t1
_Part = tuple[int, float, float, np.ndarray, int]
_Clipped = tuple[list[int], list[ModeInfo], list[_Part]]


def _clip(model: HybridModel, segments: list[Segment], t0: float, t1: float) -> _Clipped:
    """The modes met, their flow data, and the segments' parts within ``[t0, t1]``, grouped
    by mode: group (an index into the modes met), start, end, start state, number of
    sub-intervals."""
    parts: list[_Part] = []
    met: dict[int, tuple[int, ModeInfo]] = {}
    for seg in segments:
        a, b = max(seg.t0, t0), min(seg.t1, t1)
        if b <= a:
            continue
        mode = model.modes[seg.mode]
        if seg.mode not in met:
            met[seg.mode] = (len(met), mode_info(mode))
        g, info = met[seg.mode]
        za = scipy.linalg.expm(mode.M * (a - seg.t0)) @ seg.z0 if a > seg.t0 else seg.z0
        parts.append((g, a, b, za, max(1, math.ceil((b - a) / info.series_reach
                                                    * (1 - 1e-12)))))
    parts.sort(key=lambda p: p[0])
    return list(met), [info for _, info in met.values()], parts


def _merge(clipped: list[_Clipped]
           ) -> tuple[list[int], list[int], list[Series], list[_Part]]:
    """Every item's groups and parts in one list: the groups' items, modes and series,
    item by item (an item's groups follow the previous items'), and the parts with
    their groups renumbered so, hence still sorted by group."""
    group_item: list[int] = []
    group_mode: list[int] = []
    series: list[Series] = []
    parts: list[_Part] = []
    for i, (modes, infos, own) in enumerate(clipped):
        base = len(group_mode)
        group_item += [i] * len(modes)
        group_mode += modes
        series += [info.series for info in infos]
        parts += [(base + p[0],) + p[1:] for p in own]
    return group_item, group_mode, series, parts


def _sample_states(series: list[Series], seg_cut: list[int], delta: np.ndarray,
                   z0: np.ndarray, counts: list[int]) -> np.ndarray:
    """The states at the samples of every sub-interval of every part, (S, POINTS, N).

    ``expm(M s)`` at the samples of a part's sub-interval from its group's series
    (parts ``seg_cut[g]:seg_cut[g+1]`` are group ``g``), the sub-interval starts
    by doubling, then one product per part: the parts' counts may differ by much,
    and one batched product would compute every part up to the largest count.
    """
    k, N = z0.shape
    V = _vander_t((delta[:, None] * _SAMPLES).ravel(), max(s.K for s in series) + 1)
    E = _flows(series, [POINTS * c for c in seg_cut], V).reshape(k, POINTS, N, N)
    Zs = _starts(E[:, -1], z0, max(counts))  # phi = expm(M delta)
    Z = np.empty((sum(counts), POINTS, N))
    flat = Z.reshape(-1, POINTS * N)
    e = 0
    for p, c in enumerate(counts):
        np.matmul(Zs[p, :, :c].T, E[p].reshape(POINTS * N, N).T, out=flat[e:e + c])
        e += c
    return Z


def _subintervals(batch: _Batch, clipped: list[_Clipped]) -> _Subs:
    """All sub-intervals of every item's clipped parts (each item has at least one)."""
    group_item, group_mode, series, parts = _merge(clipped)
    groups = [p[0] for p in parts]
    seg_cut = [bisect_left(groups, g) for g in range(len(series) + 1)]
    counts = [p[4] for p in parts]
    n_sub = np.array(counts)
    a = np.array([p[1] for p in parts])
    b = np.array([p[2] for p in parts])
    delta = (b - a) / n_sub
    Z = _sample_states(series, seg_cut, delta, np.array([p[3] for p in parts]), counts)
    ends = np.cumsum(n_sub)
    part = np.repeat(np.arange(len(parts)), n_sub)  # the part of each sub-interval
    own = np.arange(len(part)) - (ends - n_sub)[part]  # its index within the part
    delta_s = delta[part]
    T = a[part][:, None] + delta_s[:, None] * (own[:, None] + _SAMPLES)
    T[ends - 1, -1] = b  # each part's last sample is its end
    item = np.array(group_item)[groups][part]
    mode = np.array(group_mode)[groups][part]
    # The exact input states, each item at its own frequencies.
    Z[:, :, batch.kind.n:] = _inputs(batch.omegas[item][:, None, :], T)
    ends_l = ends.tolist()
    cut = [0] + [ends_l[c - 1] for c in seg_cut[1:]]
    first = np.searchsorted(item, np.arange(len(clipped) + 1))
    return _Subs(group_item, group_mode, cut, series, first, item, mode, T[:, 0], delta_s,
                 Z.transpose(1, 0, 2), _signals_at(batch, mode, group_item, group_mode, cut, Z))


def _signals_at(batch: _Batch, subs_mode: np.ndarray, group_item: list[int],
                group_mode: list[int], cut: list[int], Z: np.ndarray) -> np.ndarray:
    """Every signal at the states ``Z`` (S, POINTS, N), shape (POINTS, S, n_sig).

    One product per (item, mode) group, with that item's matrices, on the
    contiguous rows of ``Z``; the quadratic forms' dot products and their placing
    for all groups at once; closures group by group.
    """
    S, _, N = Z.shape
    kind = batch.kind
    n_sig = kind.rows.shape[1]
    width = kind.lifted.shape[2]
    Z2 = Z.reshape(-1, N)
    P = np.empty((S * POINTS, width))
    for g, (i, m) in enumerate(zip(group_item, group_mode, strict=True)):
        r0, r1 = POINTS * cut[g], POINTS * cut[g + 1]
        np.matmul(Z2[r0:r1], batch.tables[i].lifted[m], out=P[r0:r1])
    # Sample by sample from here on, (POINTS, S, n_sig): the order the statistics reduce in.
    Y = np.ascontiguousarray(P[:, :n_sig].reshape(S, POINTS, n_sig).transpose(1, 0, 2))
    if width > n_sig:
        # z^T Q z = (z^T Q) . z for every form of every point.
        n_f = (width - n_sig) // N
        q = np.einsum("kfn,kn->kf", P[:, n_sig:].reshape(-1, n_f, N), Z2)
        q = q.reshape(S, POINTS, n_f).transpose(1, 0, 2)
        for idx, modes in kind.form_sets:
            sel = _having(subs_mode, modes)
            Y[:, sel, idx] = q[:, sel, np.arange(idx.size)]
    if any(kind.closures):
        for g, (i, m) in enumerate(zip(group_item, group_mode, strict=True)):
            s0, s1 = cut[g], cut[g + 1]
            Zt = Z2[POINTS * s0:POINTS * s1].T  # (N, points): the long axis last
            for c, fn in batch.tables[i].closures[m]:
                Y[:, s0:s1, c] = np.broadcast_to(fn(Zt), Zt.shape[1]).reshape(s1 - s0, POINTS).T
    return Y


def _having(mode: np.ndarray, modes: tuple[int, ...] | None) -> slice | np.ndarray:
    """The sub-intervals (by ``mode``) in one of ``modes`` (None: all), as an index of the
    sub-interval axis that goes next to an index array of signals: a slice, or a column."""
    if modes is None:
        return slice(None)
    return np.flatnonzero(np.isin(mode, modes))[:, None]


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
    # The batch's helpers with one item (not through segment_stats_many: a caller such
    # as steady_state holds the BLAS limit already, and there is nothing to group).
    return _layout_stats([(model, segments, t0, t1)], [_signal_table(model)])[0]


def segment_stats_many(items: Sequence[tuple[HybridModel, list[Segment], float, float]]
                       ) -> list[dict[str, OutputStats]]:
    """:func:`segment_stats` of many pieces of trajectory at once.

    Items whose models share a signal layout (one compiled model at different
    parameter values: the same modes, states, outputs and kinds of outputs)
    are done in one pass, so the fixed cost of the numpy calls is paid once
    per layout rather than once per item; their matrices, input frequencies,
    segments and intervals may all differ. Items of other layouts are done
    in a pass of their own (one per layout).

    Parameters
    ----------
    items : sequence of (HybridModel, list of Segment, float, float)
        ``(model, segments, t0, t1)`` as :func:`segment_stats` takes them.

    Returns
    -------
    list of dict of OutputStats
        One per item, in order: ``segment_stats(*item)`` to rounding (an item whose
        interval holds no segment: ``-inf``, ``inf``, ``nan``, ``nan`` as there).
    """
    tables = [_signal_table(model) for model, *_ in items]
    layouts: dict[tuple, list[int]] = {}
    for k, table in enumerate(tables):
        layouts.setdefault(table.layout, []).append(k)
    out: list[dict[str, OutputStats]] = [{} for _ in items]
    with _single_threaded():  # tiny matrices: threaded BLAS only slows them down
        for idx in layouts.values():
            for k, stats in zip(idx, _layout_stats([items[k] for k in idx],
                                                   [tables[k] for k in idx]), strict=True):
                out[k] = stats
    return out


def _layout_stats(items: list[_Item], tables: list[_SignalTable]
                  ) -> list[dict[str, OutputStats]]:
    """The statistics of items whose signal tables share a layout."""
    out: list[dict[str, OutputStats]] = [{} for _ in items]
    todo: list[tuple[int, _Clipped]] = []
    for k, (model, segments, t0, t1) in enumerate(items):
        clipped = _clip(model, segments, t0, t1)
        if clipped[2]:
            todo.append((k, clipped))
        else:  # no segment in the interval
            nan = float("nan")
            out[k] = {name: OutputStats(-np.inf, np.inf, nan, nan) for name in tables[k].names}
    if todo:
        batch = _Batch.of([items[k][0] for k, _ in todo], [tables[k] for k, _ in todo])
        span = np.array([items[k][3] - items[k][2] for k, _ in todo])
        for (k, _), stats in zip(todo, _batch_stats(batch, [c for _, c in todo], span),
                                 strict=True):
            out[k] = stats
    return out


def _batch_stats(batch: _Batch, clipped: list[_Clipped],
                 span: np.ndarray) -> list[dict[str, OutputStats]]:
    """The statistics of every item of ``batch`` (``span``: the lengths of their intervals)."""
    subs = _subintervals(batch, clipped)
    mean, ms = _means(subs, span)
    best = _extremes(batch, subs)
    # (I, n_sig, 4): max, min, mean, rms, as Python floats in one conversion.
    table = np.empty(mean.shape + (4,))
    table[:, :, 0] = best[:, 0]
    np.negative(best[:, 1], out=table[:, :, 1])
    table[:, :, 2] = mean
    np.sqrt(np.maximum(ms, 0.0), out=table[:, :, 3])
    names = batch.kind.names
    return [{name: OutputStats(*v) for name, v in zip(names, per, strict=True)}
            for per in table.tolist()]


def _means(subs: _Subs, span: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and mean square of every signal of every item, (I, n_sig) each.

    Gauss-Legendre sums over the nodes of every sub-interval at once (weights
    ``0.5 delta w_i / span``), then summed item by item over its sub-intervals.
    """
    Yn = subs.Y[1:-1]
    Wy = ((0.5 / span)[subs.item] * subs.delta * _W[:, None])[:, :, None] * Yn
    first = subs.first[:-1]
    mean = np.add.reduceat(Wy.sum(axis=0), first, axis=0)
    ms = np.add.reduceat((Wy * Yn).sum(axis=0), first, axis=0)
    return mean, ms


def _candidates(kind: _SignalTable, subs: _Subs, C: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The samples' extrema and the sub-intervals that may exceed them.

    Returns the best samples of every item (I, 2, n_sig) (side 0: max of y, side 1:
    max of -y) and, per candidate, its sub-interval, side and signal, sorted by
    sub-interval.
    """
    Y = subs.Y
    sub_best = np.empty((Y.shape[1], 2, Y.shape[2]))  # (S, 2, n_sig)
    np.max(Y, axis=0, out=sub_best[:, 0])
    np.negative(np.min(Y, axis=0), out=sub_best[:, 1])
    best = np.maximum.reduceat(sub_best, subs.first[:-1], axis=0)
    # Between neighbouring samples h apart the interpolant p exceeds the larger by at
    # most h^2/8 max|p''| <= h^2/8 sum_k |c_k| P_k''(1), the same bound for y and -y.
    # For an affine or quadratic signal p is y to far below rounding (the coefficients
    # beyond NODES decay like 1/j!), so a sub-interval where best sample + bound is
    # not above its item's best sample holds no value above it: polishing it cannot
    # change the result. (A constant signal has c_k = 0 exactly: no candidate at all.)
    reach = (_CURVATURE @ np.abs(C)).reshape(Y.shape[1:])  # (S, n_sig)
    cand = sub_best + reach[:, None, :] > best[subs.item]
    if any(kind.closures):
        # A closure (abs, min, ...) may have a kink, where p says nothing about y: on
        # sub-intervals the interpolant does not resolve, the former rule (the
        # CANDIDATES best samples of each signal and side; a bounded search there).
        tail = np.abs(C[-2:]).max(axis=0).reshape(reach.shape)
        unresolved = ~(tail <= RESOLVED * np.abs(Y[1:-1]).max(axis=0))
        unresolved &= kind.closure[subs.mode]
        if unresolved.any():
            top = _top(sub_best, subs.first, unresolved)
            cand = (cand & ~unresolved[:, None, :]) | (top & unresolved[:, None, :])
    j, side, sig = np.nonzero(cand)
    return best, j, side, sig


def _top(sub_best: np.ndarray, first: np.ndarray, unresolved: np.ndarray) -> np.ndarray:
    """Per item (sub-intervals ``first[i]:first[i+1]``) with an unresolved signal: its
    :data:`CANDIDATES` sub-intervals with the best samples, per side and signal."""
    top = np.zeros(sub_best.shape, dtype=bool)
    for i in range(len(first) - 1):
        s0, s1 = int(first[i]), int(first[i + 1])
        if not unresolved[s0:s1].any():
            continue  # nothing of this item is taken from `top`
        if CANDIDATES < s1 - s0:
            rank = np.argpartition(-sub_best[s0:s1], CANDIDATES - 1, axis=0)[:CANDIDATES]
            np.put_along_axis(top[s0:s1], rank, True, axis=0)
        else:
            top[s0:s1] = True
    return top


def _extremes(batch: _Batch, subs: _Subs) -> np.ndarray:
    """Max of ``y`` and of ``-y`` of every signal of every item, (I, 2, n_sig): the
    samples, then the candidate sub-intervals polished."""
    Yn = subs.Y[1:-1]  # (NODES, S, n_sig)
    # Legendre coefficients of every interpolant, from y minus its first node value:
    # the same coefficients but c_0, without the rounding noise of a large offset.
    C = _TO_LEG @ (Yn - Yn[0]).reshape(NODES, -1)  # (NODES, S n_sig)
    best, j, side, sig = _candidates(batch.kind, subs, C)
    if j.size:
        np.maximum.at(best, (subs.item[j], side, sig), _polished(batch, subs, C, j, side, sig))
    return best


def _polished(batch: _Batch, subs: _Subs, C: np.ndarray, j: np.ndarray, side: np.ndarray,
              sig: np.ndarray) -> np.ndarray:
    """``sign * y`` at the maximum of each candidate (sub-interval ``j``, signal ``sig``)."""
    sgn = _SIGNS[side]
    vals = subs.Y[1:-1, j, sig] * sgn  # (NODES, n_c): maximise sign * y
    x, poly = _polish(vals)
    mode_c, item_c = subs.mode[j], subs.item[j]
    affine = batch.kind.affine[mode_c, sig]
    # Exact values at the polished instants: affine signals through the exact state.
    # The candidates are sorted by sub-interval, hence grouped by (item, mode): per
    # group, expm(M s) = sum_k s^k P[k] from the series, then one product per candidate.
    s = 0.5 * subs.delta[j] * (x + 1.0)
    N, n = subs.Z.shape[2], batch.kind.n
    cut = np.searchsorted(j, subs.cut).tolist()
    V = _vander_t(s, max(ser.K for ser in subs.series) + 1)
    E = _flows(subs.series, cut, V).reshape(-1, N, N)
    Z = np.matmul(E, subs.Z[0, j][:, :, None])[:, :, 0]  # (n_c, N)
    Z[:, n:] = _inputs(batch.omegas[item_c], subs.t[j] + s)
    exact = sgn * np.einsum("cn,cn->c", batch.rows[item_c, mode_c, sig], Z)
    if affine.all():
        return exact
    # Non-affine: the interpolant's value where it resolves the signal, else a search.
    tail = np.abs(C[-2:, j * subs.Y.shape[2] + sig]).max(axis=0)
    resolved = tail <= RESOLVED * np.abs(vals).max(axis=0)
    value = np.where(affine, exact, np.where(resolved, poly, -np.inf))
    closure = batch.kind.closure[mode_c, sig]
    n_sig = batch.kind.rows.shape[1]
    for c in np.flatnonzero(~affine & ~resolved).tolist():
        i, m, k = int(item_c[c]), int(mode_c[c]), int(j[c])
        if not closure[c]:
            # A quadratic form has no kink: "unresolved" is the rounding of its terms
            # (a product of large factors). Its exact value at the polished instant.
            f = int(np.flatnonzero(batch.kind.forms[m] == sig[c])[0])
            Q = batch.tables[i].lifted[m][:, n_sig + f * N:n_sig + (f + 1) * N]
            value[c] = sgn[c] * float(Z[c] @ Q @ Z[c])
            continue
        value[c] = _bounded_search(batch.models[i], m, float(subs.t[k]), subs.Z[0, k],
                                   float(subs.delta[k]), int(sig[c]), int(sgn[c]))
    return value


def _polish(vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Maximum of the interpolant of each column of node values: where (x) and how high.

    Start from the best point of a fine grid of the interpolant; then Newton on
    ``p' = 0`` with the interpolant's Taylor polynomial about that point (``|u|``
    at most one grid step), only where the curvature says maximum.
    """
    vt = vals.T  # (n_c, NODES): a candidate per row, so the products below are contiguous
    g_idx = np.argmax(vt @ _FINE_T, axis=1)
    # Taylor coefficients of p about x_g, p^(m)(x_g) / m!: one product per candidate;
    # those of p' and of -p'' (the last one zero) by the powers' factors.
    T = np.matmul(_LOCAL[g_idx], vt[:, :, None])[:, :, 0].T  # (LOCAL_DEGREE + 1, n_c)
    D = np.zeros((2, LOCAL_DEGREE, len(g_idx)))
    np.multiply(T[1:], _M1[:, None], out=D[0])
    np.multiply(T[2:], -_M2[:, None], out=D[1, :-1])
    u_lo, u_hi = _U_LO[g_idx], _U_HI[g_idx]
    u = np.zeros(len(g_idx))
    g1, g2 = D[:, 0]  # at u = 0 the powers of u are 1, 0, 0, ...: no product
    for it in range(NEWTON):
        if it:
            g1, g2 = (D * _vander_t(u, LOCAL_DEGREE)).sum(axis=1)
        # A maximum of sign*y: Newton only where the curvature agrees (-p'' > 0);
        # elsewhere the step is zero, so such a point stays where it is.
        step = np.divide(g1, g2, out=np.zeros_like(g1), where=g2 > 0)
        u = np.minimum(np.maximum(u + step, u_lo), u_hi)
    x = np.minimum(np.maximum(_FINE_X[g_idx] + u, -1.0), 1.0)
    poly = (T * _vander_t(u, LOCAL_DEGREE + 1)).sum(axis=0)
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
