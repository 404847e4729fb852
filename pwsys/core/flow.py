"""Exact flow of one linear mode ``z' = M z`` and what the event search needs.

A step of length ``h`` is ``z <- expm(M h) z`` with no truncation error, for
any ``M`` (singular, defective, resonant). :class:`ModeFlow` caches, per mode,

* the event-search step ``h``, bounded by the fastest eigenvalue of ``M`` so
  that on one step a guard and its first two derivatives change sign at most
  once each (the basis of the no-missed-crossing argument in ``events.py``);
* the stack ``expm(M k h)`` for ``k = 1..K`` so that a block of ``K`` steps
  is one ``einsum`` instead of ``K`` Python-level products;
* the guard rows with their first and second time derivatives
  (``G``, ``G M``, ``G M^2``), so guard values and slopes along a block are
  one matrix product;
* a :class:`Series`: the Taylor coefficients ``M^k / k!`` of ``expm(M tau)``,
  valid up to the search step, so that an event refinement within one step
  evaluates polynomials instead of matrix exponentials, and a propagation
  over any span is a few step powers times one polynomial
  (:meth:`ModeFlow.expm`; ``scipy.linalg.expm`` only beyond that).

:func:`mode_flow` keeps the flows of a mode on the mode itself: a steady-state
search simulates the same model many times, and the exponentials do not change.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
from scipy.linalg.lapack import dgebal as _gebal
from scipy.linalg.lapack import dgeev as _geev

from .model import Mode

BLOCK = 64  # search steps per block: a forcing period (64 steps by default) in one
SAMPLE_CHUNK = 128
THETA = 0.5  # radians of the fastest mode per search step
# Largest nu * tau (nu: norm of the balanced M) on which the Taylor series of
# expm(M tau) is used; beyond it (a strongly non-normal M) callers use expm.
SERIES_REACH = 4.0
SERIES_TAIL = 2.0 ** -64  # bound on the neglected tail, relative to |z| (balanced norm)
_FLOW_CACHE = "_pwsys_flows"  # attribute of a Mode holding its flows
_FLOW_CACHE_SIZE = 8
_COMPOSE_STEPS = 4  # blocks of step powers ModeFlow.expm multiplies at most


def balanced_norm(M: np.ndarray) -> float:
    """Infinity norm of ``M`` after diagonal balancing (a bound on its spectral radius).

    Diagonal scaling is exact in the sense that matters here: the entrywise
    relative rounding of ``M^k`` does not depend on it, so the norm of the
    balanced matrix, not of ``M`` with its mixed physical units, says how fast
    the Taylor terms ``(M tau)^k / k!`` decay.
    """
    if M.size == 0 or not np.any(M):
        return 0.0
    # LAPACK's gebal directly: what scipy.linalg.matrix_balance(M, permute=False)[0]
    # returns, without its wrapper's cost (it was a tenth of building a flow).
    B = _gebal(np.asarray(M, dtype=float), scale=1, permute=0)[0]
    return float(np.maximum.reduce(np.add.reduce(np.abs(B), axis=1)))


def spectral_radius(M: np.ndarray) -> float:
    """Largest eigenvalue modulus of ``M`` (LAPACK's geev, as ``np.linalg.eigvals``)."""
    if M.size == 0:
        return 0.0
    wr, wi, _, _, info = _geev(M, compute_vl=0, compute_vr=0)
    if info != 0:  # let numpy raise its LinAlgError (or succeed where this did not)
        return float(np.max(np.abs(np.linalg.eigvals(M))))
    return float(np.maximum.reduce(np.abs(wr + 1j * wi)))


class Series:
    """Taylor coefficients of ``expm(M tau)`` for ``|tau| <= tau_max``.

    ``expm(M tau) = sum_k tau^k P[k]`` with ``P[k] = M^k / k!``, truncated
    where the tail (bounded by ``(nu tau)^(K+1) / (K+1)!`` in the balanced
    norm) is below :data:`SERIES_TAIL`; meant for ``nu * tau_max <=
    SERIES_REACH``, where the terms decay from the start.
    """

    def __init__(self, M: np.ndarray, tau_max: float, nu: float | None = None):
        self.nu = balanced_norm(M) if nu is None else nu
        self.tau_max = tau_max
        x = self.nu * tau_max if self.nu > 0 else 0.0
        K, term = 0, 1.0
        while term * math.exp(x) > SERIES_TAIL and K < 200:
            K += 1
            term *= x / K
        self.K = K
        N = M.shape[0]
        P = np.empty((K + 1, N, N))
        P[0] = np.eye(N)
        if K:
            # Powers of A = M tau_max (balanced norm x <= SERIES_REACH, so A^k stays
            # moderate) by doubling, A^(j+d) = A^j A^d: log2(K) batched products instead
            # of K small ones (a series was a third of building a mode's flow).
            s = tau_max if tau_max > 0 and math.isfinite(tau_max) else 1.0
            P[1] = M * s
            done = 1
            while done < K:
                c = min(done, K - done)
                np.matmul(P[1:1 + c], P[done], out=P[done + 1:done + 1 + c])
                done += c
            # M^k / k! = A^k c_k with c_k = prod_{j<=k} 1 / (j s), a running product (in
            # range for M from 1e-8 to 1e8 with mixed units: the same as the former
            # recurrence, see tests/test_flow.py).
            c = np.multiply.accumulate(1.0 / (np.arange(1, K + 1, dtype=float) * s))
            P[1:] *= c[:, None, None]
        self.P = P
        self._k = np.arange(K + 1, dtype=float)

    def powers(self, taus: np.ndarray | float) -> np.ndarray:
        """``taus[..., None] ** k`` for ``k = 0..K``, shape ``taus.shape + (K+1,)``."""
        return np.asarray(taus, dtype=float)[..., None] ** self._k

    def vectors(self, z: np.ndarray) -> np.ndarray:
        """``P[k] @ z`` for every ``k``: shape (K+1, N), or (K+1, N, m) for ``z`` (N, m)."""
        return self.P @ z

    def matrices(self, taus: np.ndarray) -> np.ndarray:
        """``expm(M tau)`` for every ``tau`` in ``taus``: shape (len(taus), N, N)."""
        K1, N = self.P.shape[0], self.P.shape[1]
        # tensordot(powers, P, 1) as one plain matrix product (no tensordot wrapper).
        return (self.powers(taus) @ self.P.reshape(K1, N * N)).reshape(-1, N, N)


class ModeInfo:
    """What a mode's flows share whatever their step: spectrum, guard rows, Taylor series.

    Kept on the mode by :func:`mode_info`, built once per parameter set.
    """

    def __init__(self, mode: Mode):
        M = mode.M
        N = M.shape[0]
        self.rho = spectral_radius(M)
        self.nu = balanced_norm(M)
        G = np.array([g.row for g in mode.guards]).reshape(len(mode.guards), N)
        self.n_guards = G.shape[0]
        # Rows for g, g', g'' stacked: values along a block are one product.
        self.ladder = np.vstack([G, G @ M, G @ M @ M]) if len(G) else G
        self.abs_guards = np.abs(G)  # rounding scale of g at entry: |G| |z|
        self._entry: tuple[np.ndarray, np.ndarray] | None = None
        # Longest span of the series: half a radian of the fastest mode (what the
        # search step and the metrics' sub-intervals use) and within SERIES_REACH.
        reach = np.inf
        if self.rho > 0:
            reach = THETA / self.rho
        if self.nu > 0:
            reach = min(reach, SERIES_REACH / self.nu)
        self.series_reach = reach if np.isfinite(reach) else 1.0
        # Per guard: its rows (g, g', g'') and |row| (event refinement).
        self.guard_rows = [(self.ladder[[i, self.n_guards + i, 2 * self.n_guards + i]],
                            np.abs(G[i])) for i in range(self.n_guards)]
        self._M = M
        self._series: Series | None = None
        self._guard_series: np.ndarray | None = None
        self.flows: dict[float, ModeFlow] = {}

    def _entry_data(self) -> tuple[np.ndarray, np.ndarray]:
        # G M^k and |G| |M|^k (k = 0..N): the entry derivatives of every guard and
        # their rounding scales as two matrix products. Built only when a guard sits at
        # zero on entry (the usual entry needs g and g' alone: the ladder's rows).
        if self._entry is None:
            G, M = self.ladder[: self.n_guards], self._M
            rows, scales = [G], [self.abs_guards]
            A = np.abs(M)
            for _ in range(M.shape[0]):
                rows.append(rows[-1] @ M)
                scales.append(scales[-1] @ A)
            self._entry = (np.concatenate(rows), np.concatenate(scales))
        return self._entry

    @property
    def entry_rows(self) -> np.ndarray:
        """``G M^k`` for ``k = 0..N`` stacked: shape ((N+1) n_guards, N)."""
        return self._entry_data()[0]

    @property
    def entry_scales(self) -> np.ndarray:
        """``|G| |M|^k`` for ``k = 0..N`` stacked, the rounding scales of :attr:`entry_rows`."""
        return self._entry_data()[1]

    @property
    def series(self) -> Series:
        """Taylor series of ``expm(M tau)`` for ``tau <= series_reach``."""
        if self._series is None:
            self._series = Series(self._M, self.series_reach, self.nu)
        return self._series

    @property
    def guard_series(self) -> np.ndarray:
        """``row_i M^k / k!`` of every guard: shape (n_guards, K+1, N)."""
        if self._guard_series is None:
            self._guard_series = np.einsum("gn,knm->gkm", self.ladder[: self.n_guards],
                                           self.series.P)
        return self._guard_series


def mode_info(mode: Mode) -> ModeInfo:
    """The :class:`ModeInfo` of ``mode``, cached on the mode.

    The key is the bytes of ``M`` and of the guard rows, so a mode whose arrays
    were changed in place is not served stale data. The cache is a plain
    attribute of the (frozen) Mode: it goes when the mode goes (a new parameter
    set is a new model with new modes).
    """
    key = mode.M.tobytes() + b"".join(g.row.tobytes() for g in mode.guards)
    cached = mode.__dict__.get(_FLOW_CACHE)
    if cached is None or cached[0] != key:
        cached = (key, ModeInfo(mode))
        object.__setattr__(mode, _FLOW_CACHE, cached)
    return cached[1]


class ModeFlow:
    """Cached exact propagators of one mode."""

    def __init__(self, mode: Mode, h_max: float, info: ModeInfo | None = None):
        self.mode = mode
        self.M = mode.M
        N = self.M.shape[0]
        info = mode_info(mode) if info is None else info
        self.info = info
        rho = info.rho
        self.rho = rho
        self.h = min(h_max, THETA / rho) if rho > 0 else h_max
        powers = np.empty((BLOCK, N, N))
        if self.h <= info.series_reach:
            # Within the series' reach its sum is expm(M h) to rounding (tail below
            # SERIES_TAIL), and the series is built anyway for event refinement.
            powers[0] = info.series.matrices(np.array([self.h]))[0]
        else:
            powers[0] = scipy.linalg.expm(self.M * self.h)
        done = 1
        while done < BLOCK:  # by doubling: phi^(k+1+done) = phi^(k+1) phi^done
            c = min(done, BLOCK - done)
            np.matmul(powers[:c], powers[done - 1], out=powers[done:done + c])
            done += c
        self.powers = powers  # expm(M (k+1) h)
        self.n_guards = info.n_guards
        self.ladder = info.ladder
        self._dt_cache: dict[float, np.ndarray] = {}
        self._expm_memo: dict[float, np.ndarray] = {}

    @property
    def entry_rows(self) -> np.ndarray:
        """The mode's :attr:`ModeInfo.entry_rows`."""
        return self.info.entry_rows

    @property
    def entry_scales(self) -> np.ndarray:
        """The mode's :attr:`ModeInfo.entry_scales`."""
        return self.info.entry_scales

    @property
    def series(self) -> Series | None:
        """Taylor data for event refinement within one search step (None: use expm)."""
        if self.n_guards and self.h <= self.info.series_reach * (1 + 1e-12):
            return self.info.series
        return None

    @property
    def guard_series(self) -> np.ndarray | None:
        """``row_i M^k / k!`` of every guard: shape (n_guards, K+1, N), with :attr:`series`."""
        return self.info.guard_series if self.series is not None else None

    def expm(self, tau: float) -> np.ndarray:
        """``expm(M tau)``; the last few are kept (a run's last segment asks three times:
        its samples, its end state, its sensitivity)."""
        E = self._expm_memo.get(tau)
        if E is None:
            if len(self._expm_memo) >= 4:
                self._expm_memo.pop(next(iter(self._expm_memo)))
            E = self._expm_memo[tau] = self._compose(tau)
        return E

    def _compose(self, tau: float) -> np.ndarray:
        """``expm(M tau) = expm(M k h) expm(M r)``: cached step powers and the series.

        ``r = tau - k h`` lies in ``[0, h)``, within the series' reach (a
        polynomial, no Pade approximant); ``expm(M k h)`` is at most
        :data:`_COMPOSE_STEPS` products with cached powers ``expm(M j h)``,
        ``j <= BLOCK``. Longer spans, or a step beyond the series' reach, go
        to ``scipy.linalg.expm``. Both are exact to rounding (see the tests).
        """
        h = self.h
        info = self.info
        if not (0.0 <= tau <= _COMPOSE_STEPS * BLOCK * h) or h > info.series_reach:
            return scipy.linalg.expm(self.M * tau)
        k = int(tau / h)
        r = tau - k * h
        if r < 0.0:  # tau / h rounded up to an integer
            k -= 1
            r = tau - k * h
        elif r >= h:
            k += 1
            r = tau - k * h
        E = info.series.matrices(np.array([max(r, 0.0)]))[0]
        while k > 0:
            c = min(k, BLOCK)
            E = self.powers[c - 1] @ E
            k -= c
        return E

    def propagate(self, z: np.ndarray, tau: float) -> np.ndarray:
        """Exact state after time ``tau`` from ``z``."""
        if tau == 0.0:
            return z.copy()
        return self.expm(tau) @ z

    def block(self, z: np.ndarray, steps: int) -> np.ndarray:
        """States after ``1..steps`` search steps (``steps <= BLOCK``), shape (steps, N)."""
        return np.einsum("kij,j->ki", self.powers[:steps], z)

    def sample(self, z: np.ndarray, tau0: float, dt: float, count: int) -> np.ndarray:
        """States at offsets ``tau0 + k dt`` (``k = 0..count-1``) from ``z``, shape (count, N).

        Chunks of :data:`SAMPLE_CHUNK` samples are one ``einsum`` with cached
        exact powers ``expm(M k dt)``; rounding accumulates only once per chunk.
        """
        N = self.M.shape[0]
        out = np.empty((count, N))
        if count == 0:
            return out
        P = self._dt_cache.get(dt)
        if P is None:
            P = np.empty((SAMPLE_CHUNK + 1, N, N))
            for k in range(SAMPLE_CHUNK + 1):
                P[k] = scipy.linalg.expm(self.M * (k * dt))
            self._dt_cache[dt] = P
        zc = self.propagate(z, tau0)
        for start in range(0, count, SAMPLE_CHUNK):
            c = min(SAMPLE_CHUNK, count - start)
            out[start:start + c] = np.einsum("kij,j->ki", P[:c], zc)
            zc = P[SAMPLE_CHUNK] @ zc
        return out

    def derivatives(self, z: np.ndarray, order: int) -> np.ndarray:
        """Guard values and time derivatives up to ``order`` at ``z``: shape (order+1, n_guards)."""
        out = np.empty((order + 1, self.n_guards))
        v = z
        G = self.ladder[: self.n_guards]
        for k in range(order + 1):
            out[k] = G @ v
            v = self.M @ v
        return out


def mode_flow(mode: Mode, h_max: float) -> ModeFlow:
    """The :class:`ModeFlow` of ``mode`` for ``h_max``, cached on the mode.

    A steady-state search runs the same model (same period, same modes) many
    times; its flows are built once. Flows are keyed by their actual step
    (``h_max`` beyond half a radian of the fastest mode gives the same flow).
    """
    info = mode_info(mode)
    h = min(h_max, THETA / info.rho) if info.rho > 0 else h_max
    flow = info.flows.get(h)
    if flow is None:
        if len(info.flows) >= _FLOW_CACHE_SIZE:
            info.flows.pop(next(iter(info.flows)))
        flow = info.flows[h] = ModeFlow(mode, h_max, info)
    return flow
