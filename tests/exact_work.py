"""Reference quadratures shared by the tests (independent of pwsys's metrics and kernels)."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm
from scipy.optimize import minimize_scalar


def exact_work(hm, run) -> float:
    """Integral of power_in - power_loss over the run, segment by segment.

    Gauss-Legendre (24 nodes) on the exact flow of each segment, cut into
    pieces of at most one radian of the fastest eigenvalue, so the quadrature
    error is far below the 1e-9 the balance is held to.
    """
    nodes, weights = np.polynomial.legendre.leggauss(24)
    i_in = hm.output_names.index("power_in")
    i_loss = hm.output_names.index("power_loss")
    total = 0.0
    for seg in run.segments:
        mode = hm.modes[seg.mode]
        rho = float(np.max(np.abs(np.linalg.eigvals(mode.M))))
        pieces = max(1, int(np.ceil((seg.t1 - seg.t0) * rho)))
        edges = np.linspace(seg.t0, seg.t1, pieces + 1)
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            s = a + (b - a) * (nodes + 1) / 2
            Z = np.array([expm(mode.M * (si - seg.t0)) @ seg.z0 for si in s])
            Z[:, hm.n:] = hm.generator.states(s)
            Y = mode.outputs(Z)
            total += (b - a) / 2 * float(weights @ (Y[:, i_in] - Y[:, i_loss]))
    return total


def reference_stats(hm, segments, t0: float, t1: float) -> dict:
    """Mean/rms by Gauss-Legendre (24 nodes per radian) and max/min by a dense grid
    (0.05 rad) whose every local extremum is polished with bounded scalar searches, all on
    ``expm`` of each segment."""
    names = list(hm.state_names) + list(hm.output_names)
    nodes, weights = np.polynomial.legendre.leggauss(24)
    integ, integ2 = np.zeros(len(names)), np.zeros(len(names))
    cands: list[tuple[float, float, object, float, float, int, tuple[int, ...]]] = []

    def signals(mode, seg, ts):
        Z = np.array([expm(mode.M * (t - seg.t0)) @ seg.z0 for t in ts])
        Z[:, hm.n:] = hm.generator.states(ts)
        return np.hstack([Z[:, :hm.n], mode.outputs(Z)])

    for seg in segments:
        a, b = max(seg.t0, t0), min(seg.t1, t1)
        if b <= a:
            continue
        mode = hm.modes[seg.mode]
        rho = float(np.max(np.abs(np.linalg.eigvals(mode.M))))
        pieces = max(1, int(np.ceil((b - a) * rho)))
        edges = np.linspace(a, b, pieces + 1)
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            s = lo + (hi - lo) * (nodes + 1) / 2
            Y = signals(mode, seg, s)
            integ += (hi - lo) / 2 * (weights @ Y)
            integ2 += (hi - lo) / 2 * (weights @ Y**2)
        grid = np.linspace(a, b, max(3, int(np.ceil((b - a) * rho / 0.05)) + 1))
        Y = signals(mode, seg, grid)
        for i in range(len(names)):
            # The local extrema of the grid (a square touching zero between grid points
            # can lie lower than the grid's own minimum), and both ends.
            # Those within 1% of the segment's range of its best grid value: on a grid of
            # 0.05 rad a band-limited signal misses its peaks by far less.
            y = Y[:, i]
            band = 0.01 * (y.max() - y.min())
            peaks = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])
                                   & (y[1:-1] >= y.max() - band)) + 1
            dips = np.flatnonzero((y[1:-1] < y[:-2]) & (y[1:-1] <= y[2:])
                                  & (y[1:-1] <= y.min() + band)) + 1
            for k, signs in [(0, (1, -1)), (len(grid) - 1, (1, -1))] + \
                    [(k, (1,)) for k in peaks.tolist()] + [(k, (-1,)) for k in dips.tolist()]:
                cands.append((Y[k, i], grid[max(k - 1, 0)], seg, grid[min(k + 1, len(grid) - 1)],
                              float(Y[k, i]), i, signs))
    out = {}
    for i, name in enumerate(names):
        best = {1: -np.inf, -1: np.inf}
        for _, lo, seg, hi, val, j, signs in cands:
            if j != i:
                continue
            mode = hm.modes[seg.mode]
            for sign in signs:
                def f(t, seg=seg, mode=mode, sign=sign, i=i):
                    return -sign * signals(mode, seg, np.array([t]))[0, i]
                r = minimize_scalar(f, bounds=(lo, hi), method="bounded",
                                    options={"xatol": 1e-14 * max(1.0, hi)})
                v = max(sign * val, -r.fun) * sign
                best[sign] = max(best[sign], v) if sign > 0 else min(best[sign], v)
        span = t1 - t0
        out[name] = (best[1], best[-1], integ[i] / span, np.sqrt(integ2[i] / span))
    return out
