"""References written independently of pwsys: the paper's equations integrated by scipy.

Nothing here imports pwsys. Each model of the library that the tests check
against brute force is written again by hand from its source (Duan & Singh
2006: the driveline's eqs 4, 5, 8, 29 and Table 2; the bi-linear system's eqs
32-35 and 40; Ferri & Heck's eqs 49-50; Hartung's eqs 51-52; the textbook
backlash oscillator), as a small hybrid system: per mode a right-hand side
and guards, each guard with a direction and the transition it makes. A run
integrates mode by mode with ``scipy.integrate.solve_ivp`` (DOP853, rtol
1e-12, a step bounded by a small fraction of the fastest time scale), locates
guard crossings with solve_ivp's own event search, applies the transition and
goes on. It also records, as non-terminal events, the zeros of any functions
asked for (the derivatives of signals, for their extrema), and integrates
signals exactly enough for means and rms (Gauss-Legendre on the dense output).

The reference knows no event iteration: a transition into a mode whose guard
sits at zero and points out (grazing) is not handled. The property tests
``assume`` such cases away with :meth:`Run.min_guard_margin`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

RTOL = 1e-12
NODES, WEIGHTS = np.polynomial.legendre.leggauss(20)

Rhs = Callable[[float, np.ndarray], np.ndarray]
Fn = Callable[[float, np.ndarray], float]
# A transition: the target mode and the state after it, from (t, state before).
Action = Callable[[float, np.ndarray], tuple[str, np.ndarray]]


@dataclass(frozen=True)
class Guard:
    fn: Fn
    direction: int  # +1 rising, -1 falling (solve_ivp's convention)
    action: Action
    text: str = ""
    # The guard proper, where ``fn`` is shifted off zero (see coulomb_element): the event
    # found on ``fn`` is moved back to the zero of ``exact`` just before it.
    exact: Fn | None = None


@dataclass(frozen=True)
class Mode:
    rhs: Rhs
    guards: tuple[Guard, ...] = ()


@dataclass
class Event:
    t: float
    source: str
    target: str
    guard: str
    before: np.ndarray
    after: np.ndarray


@dataclass
class Piece:
    mode: str
    t0: float
    t1: float
    sol: object  # solve_ivp's OdeSolution (dense output)


@dataclass
class Run:
    """A reference run: its pieces of flow, transitions and the zeros asked for."""

    system: HybridSystem
    pieces: list[Piece] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    zeros: dict[str, list[tuple[float, str, np.ndarray]]] = field(default_factory=dict)
    final_state: np.ndarray | None = None
    final_mode: str = ""

    @property
    def times(self) -> np.ndarray:
        return np.array([e.t for e in self.events])

    def state(self, t: float) -> tuple[str, np.ndarray]:
        """Mode and state at ``t`` (an event time belongs to the mode entered there)."""
        for p in self.pieces:
            if p.t0 <= t < p.t1 or (t == p.t1 == self.pieces[-1].t1 and p is self.pieces[-1]):
                return p.mode, p.sol(t)
        raise ValueError(f"t={t} outside the run")

    def extremes(self, signal: Callable[[str, float, np.ndarray], float],
                 zeros: str) -> tuple[float, float]:
        """Max and min of ``signal(mode, t, x)``: at the recorded zeros of its derivative
        (``zeros`` names them), at both ends of every piece (left and right limits)."""
        vals = [signal(m, t, x) for t, m, x in self.zeros.get(zeros, [])]
        for p in self.pieces:
            vals += [signal(p.mode, p.t0, p.sol(p.t0)), signal(p.mode, p.t1, p.sol(p.t1))]
        return max(vals), min(vals)

    def mean_rms(self, signals: Mapping[str, Callable[[str, np.ndarray, np.ndarray], object]],
                 piece: float) -> dict[str, tuple[float, float]]:
        """Mean and rms (about zero) of each signal over the run: Gauss-Legendre (20
        nodes) on sub-intervals of at most ``piece`` seconds of every piece of flow.

        ``signals[name](mode, ts, xs)`` is evaluated on arrays (``xs`` of shape
        ``(n, len(ts))``) and may return a scalar for a signal constant in a mode.
        """
        s1 = dict.fromkeys(signals, 0.0)
        s2 = dict.fromkeys(signals, 0.0)
        for p in self.pieces:
            k = max(1, int(np.ceil((p.t1 - p.t0) / piece)))
            edges = np.linspace(p.t0, p.t1, k + 1)
            half = np.diff(edges)[:, None] / 2
            ts = (edges[:-1, None] + half * (NODES + 1)).ravel()
            w = (half * WEIGHTS).ravel()
            xs = p.sol(ts)
            for name, fn in signals.items():
                y = np.broadcast_to(np.asarray(fn(p.mode, ts, xs), dtype=float), ts.shape)
                s1[name] += float(w @ y)
                s2[name] += float(w @ y**2)
        span = self.pieces[-1].t1 - self.pieces[0].t0
        return {name: (s1[name] / span, float(np.sqrt(s2[name] / span))) for name in signals}

    def min_guard_margin(self, samples: int = 20) -> float:
        """Smallest ``|g|`` at the local extrema (dense samples) of every guard of each
        piece's mode, relative to the guard's range there: near zero means grazing."""
        worst = np.inf
        for p in self.pieces:
            mode = self.system.modes[p.mode]
            if not mode.guards or p.t1 <= p.t0:
                continue
            n = max(samples, int(samples * (p.t1 - p.t0) / self.system.h_max))
            ts = np.linspace(p.t0, p.t1, n + 1)[1:-1]
            if ts.size < 3:
                continue
            xs = p.sol(ts)
            for g in mode.guards:
                v = np.array([g.fn(t, xs[:, i]) for i, t in enumerate(ts)])
                size = max(float(np.ptp(v)), 1e-300)
                inner = np.flatnonzero(((v[1:-1] >= v[:-2]) & (v[1:-1] >= v[2:]))
                                       | ((v[1:-1] <= v[:-2]) & (v[1:-1] <= v[2:]))) + 1
                if inner.size:
                    worst = min(worst, float(np.min(np.abs(v[inner]))) / size)
        return worst


@dataclass
class HybridSystem:
    """Modes by name; ``h_max`` bounds solve_ivp's step (a fraction of the fastest
    time scale, so that no crossing hides between two steps); ``atol`` per state."""

    modes: Mapping[str, Mode]
    h_max: float
    atol: np.ndarray | float = 1e-14

    def run(self, t0: float, t1: float, x0: Sequence[float], mode: str, *,
            zeros: Mapping[str, Callable[[str, float, np.ndarray], float]] | None = None,
            max_events: int = 10_000) -> Run:
        """Integrate from ``(t0, x0, mode)`` to ``t1``; the zeros of each function
        ``zeros[name](mode, t, x)`` are recorded (e.g. a signal's derivative).

        solve_ivp compares a guard's signs at step ends only, so a guard that dips
        through zero and back within one step would be missed: every guard is also
        sampled on the dense output, 16 points per step, and the first crossing in its
        direction found either way is the event (refined by brentq on the dense output).
        """
        out = Run(self)
        zeros = dict(zeros or {})
        names = list(zeros)
        for name in names:
            out.zeros[name] = []
        t, x, m = float(t0), np.array(x0, dtype=float), mode
        while True:
            spec = self.modes[m]
            guards = [self._event(g.fn, g.direction, True) for g in spec.guards]
            extra = [self._event(partial(zeros[nm], m), 0, False) for nm in names]
            event = None
            if t < t1:
                sol = solve_ivp(spec.rhs, (t, t1), x, method="DOP853", rtol=RTOL,
                                atol=self.atol, max_step=self.h_max, dense_output=True,
                                events=guards + extra or None)
                if sol.status < 0:
                    raise RuntimeError(sol.message)
                t_end = float(sol.t[-1])
                fired = [k for k in range(len(guards)) if sol.t_events[k].size]
                if fired:
                    event = (float(sol.t_events[fired[0]][0]), fired[0])
                hidden = self._dense_crossing(spec, sol, t, t_end)
                if hidden is not None and (event is None or hidden[0] < event[0]):
                    event = hidden
                    t_end = hidden[0]
                out.pieces.append(Piece(m, t, t_end, sol.sol))
                for k, nm in enumerate(names):
                    for te, ye in zip(sol.t_events[len(guards) + k],
                                      sol.y_events[len(guards) + k], strict=True):
                        if te <= t_end:
                            out.zeros[nm].append((float(te), m, ye.copy()))
            else:
                sol = None
            if event is None:
                out.final_state = sol.y[:, -1].copy() if sol is not None else x
                out.final_mode = m
                return out
            te, k = event
            g = spec.guards[k]
            if g.exact is not None:
                te = self._unshift(g, sol.sol, t, te)
                out.pieces[-1].t1 = te
            before = sol.sol(te).copy()
            target, after = g.action(te, before.copy())
            out.events.append(Event(te, m, target, g.text, before, np.asarray(after, float)))
            if len(out.events) >= max_events:
                raise RuntimeError("too many events in the reference")
            t, x, m = te, np.asarray(after, float), target

    @staticmethod
    def _unshift(g: Guard, dense, t0: float, te: float) -> float:
        """The zero of ``g.exact`` just before ``te`` (where ``g.fn`` crossed)."""
        after = g.exact(te, dense(te))
        back = 1e-12
        while te - back > t0:
            if g.exact(te - back, dense(te - back)) * after < 0:
                return float(brentq(lambda s: g.exact(s, dense(s)), te - back, te, xtol=1e-16,
                                    rtol=4 * np.finfo(float).eps))
            back *= 4
        return te

    @staticmethod
    def _dense_crossing(spec: Mode, sol, t0: float, t1: float) -> tuple[float, int] | None:
        """The first crossing, in its direction, of a guard sampled on the dense output."""
        if not spec.guards or t1 <= t0:
            return None
        steps = np.asarray(sol.t, dtype=float)
        ts = np.unique(np.concatenate([np.linspace(a, b, 17) for a, b in
                                       zip(steps[:-1], steps[1:], strict=True)] or [[t0, t1]]))
        ts = ts[(ts >= t0) & (ts <= t1)]
        xs = sol.sol(ts)
        best = None
        for k, g in enumerate(spec.guards):
            v = np.asarray(g.fn(ts, xs), dtype=float) * g.direction  # rising: - to +
            cross = np.flatnonzero((v[:-1] < 0) & (v[1:] >= 0))
            if not cross.size:
                continue
            j = int(cross[0])
            te = brentq(lambda s, g=g: g.fn(s, sol.sol(s)), ts[j], ts[j + 1], xtol=1e-15,
                        rtol=4 * np.finfo(float).eps)
            if best is None or te < best[0]:
                best = (float(te), k)
        return best

    @staticmethod
    def _event(fn: Fn, direction: int, terminal: bool) -> Fn:
        def ev(t: float, x: np.ndarray) -> float:
            return fn(t, x)

        ev.terminal = terminal
        ev.direction = direction
        return ev


# ------------------------------------------------------------------ friction elements
def coulomb_element(slip: Callable[[float, np.ndarray, float], np.ndarray],
                    stick: Rhs, gamma: Fn, capacity: float, speed: int,
                    h_max: float, atol: np.ndarray | float, creep: float = 1e-10
                    ) -> HybridSystem:
    """Stick / positive slip / negative slip of one Coulomb contact (Table 2).

    ``slip(t, x, Tf)`` is the flow with the friction force ``Tf`` (``+capacity`` in
    positive slip, ``-capacity`` in negative slip); ``stick`` the flow with the
    contact held (its slip speed ``x[speed]`` stays zero); ``gamma`` the force the
    contact must carry to stay stuck (test and decision function). Stick is left
    when ``|gamma|`` reaches ``capacity``; a slip ends when its speed reaches zero,
    into stick if ``|gamma| <= capacity`` there, else into the opposite slip.

    A slip starts at zero speed with zero acceleration (``gamma = +-capacity`` at
    breakaway): its speed grows like ``t^2`` and the first steps' rounding may put it
    on either side of zero. So a slip's end is searched where its speed passes
    ``-+creep`` (1e-10 in the speed's units): a crossing of rounding noise at the
    start is no event. The end found is then moved back to the speed's own zero.
    """
    F = capacity

    def stop(t: float, x: np.ndarray, sign: float) -> tuple[str, np.ndarray]:
        x[speed] = 0.0
        g = gamma(t, x)
        if sign > 0:
            return ("stick" if g >= -F else "slip_neg"), x
        return ("stick" if g <= F else "slip_pos"), x

    def keep(target: str) -> Action:
        return lambda t, x: (target, x)

    modes = {
        "stick": Mode(stick, (
            Guard(lambda t, x: gamma(t, x) - F, +1, keep("slip_pos"), "Gamma - F"),
            Guard(lambda t, x: gamma(t, x) + F, -1, keep("slip_neg"), "Gamma + F"))),
        "slip_pos": Mode(lambda t, x: slip(t, x, F), (
            Guard(lambda t, x: x[speed] + creep, -1, lambda t, x: stop(t, x, 1.0), "speed",
                  lambda t, x: x[speed]),)),
        "slip_neg": Mode(lambda t, x: slip(t, x, -F), (
            Guard(lambda t, x: x[speed] - creep, +1, lambda t, x: stop(t, x, -1.0), "speed",
                  lambda t, x: x[speed]),)),
    }
    return HybridSystem(modes, h_max, atol)


def driveline(p: Mapping[str, float]) -> HybridSystem:
    """Duan & Singh (2006) driveline, state ``(delta1, delta1_dot, delta2, delta2_dot)``.

    Slip: eqs (4)-(5) with ``Tf = +-Tsf``, ``TD = Tm``. Stick: eq (8),
    ``I_eq d'' + C d' + K d = Tm + T_eq sin(w t)`` with ``delta1_dot = 0``. Test and
    decision function: ``Gamma`` of eq (29). Transitions: Table 2.
    """
    I1, I2, I3, C, K = p["I1"], p["I2"], p["I3"], p["C"], p["K"]
    Tm, Tp, Tsf, w = p["Tm"], p["Tp"], p["Tsf"], 2 * np.pi * p["f"]
    al, be = I2 / I1, I2 / I3
    Ieq = I3 * (I1 + I2) / (I1 + I2 + I3)
    Teq = Tp * I3 / (I1 + I2 + I3)

    def slip(t: float, x: np.ndarray, Tf: float) -> np.ndarray:
        Te = Tm + Tp * np.sin(w * t)
        u = x[1] + x[3]
        return np.array([x[1],
                         (al * Te - C * al * u + K * x[2] - (1 + al) * Tf) / I2,
                         x[3],
                         (be * Tm - C * be * u - (1 + be) * K * x[2] + Tf) / I2])

    def stick(t: float, x: np.ndarray) -> np.ndarray:
        return np.array([0.0, 0.0, x[3],
                         (Tm + Teq * np.sin(w * t) - C * x[3] - K * x[2]) / Ieq])

    def gamma(t: float, x: np.ndarray) -> float:
        Te = Tm + Tp * np.sin(w * t)
        return I2 / (I1 + I2) * (Te - C * x[3]) + I1 / (I1 + I2) * K * x[2]

    fast = max(np.sqrt(K * (1 + be) / I2), np.sqrt(K / Ieq), w, C * (al + be) / I2)
    scale = np.array([1.0, Tp / (C + 1e-300) / 10, Tp / K, Tp / np.sqrt(K * Ieq)])
    sys_ = coulomb_element(slip, stick, gamma, Tsf, 1, 0.2 / fast, 1e-13 * scale)
    sys_.gamma = gamma  # type: ignore[attr-defined]
    sys_.accel = lambda m, t, x: sys_.modes[m].rhs(t, x)  # type: ignore[attr-defined]
    return sys_


def bilinear(p: Mapping[str, float]) -> HybridSystem:
    """Duan & Singh (2006) bi-linear system (massless link, Fig. 8).

    Stick: eq (34), ``I1e d2'' + C d2' + K d2 = Tm + I3/(I1+I3) Tp sin(w t)``,
    ``delta1_dot = 0``. Slip: eqs (32)-(33), ``I1e d1'' + C d1' +- Tsf = Teff`` with
    ``delta2`` held at ``+-Tsf/K``. Stick -> slip when ``Re = K delta2`` (eq 35)
    reaches ``+-Tsf``, with the jump of eq (40): ``delta1_dot + delta2_dot`` is
    continuous, ``delta2_dot`` drops to zero. A slip ends at ``delta1_dot = 0``.
    """
    I1, I3, C, K = p["I1"], p["I3"], p["C"], p["K"]
    Tm, Tp, Tsf, w = p["Tm"], p["Tp"], p["Tsf"], 2 * np.pi * p["f"]
    I1e = I1 * I3 / (I1 + I3)

    def teff(t: float) -> float:
        return Tm + I3 / (I1 + I3) * Tp * np.sin(w * t)

    def stick(t: float, x: np.ndarray) -> np.ndarray:
        return np.array([0.0, 0.0, x[3], (teff(t) - C * x[3] - K * x[2]) / I1e])

    def slip(sign: float) -> Rhs:
        return lambda t, x: np.array([x[1], (teff(t) - C * x[1] - sign * Tsf) / I1e, 0.0, 0.0])

    def jump(sign: float) -> Action:
        def act(t: float, x: np.ndarray) -> tuple[str, np.ndarray]:
            x = x.copy()
            x[1], x[3], x[2] = x[1] + x[3], 0.0, sign * Tsf / K
            return ("slip_pos" if sign > 0 else "slip_neg"), x
        return act

    def stop(t: float, x: np.ndarray) -> tuple[str, np.ndarray]:
        x[1] = 0.0
        return "stick", x

    modes = {
        "stick": Mode(stick, (Guard(lambda t, x: K * x[2] - Tsf, +1, jump(1.0), "Re - Tsf"),
                              Guard(lambda t, x: K * x[2] + Tsf, -1, jump(-1.0), "Re + Tsf"))),
        "slip_pos": Mode(slip(1.0), (Guard(lambda t, x: x[1], -1, stop, "delta1_dot"),)),
        "slip_neg": Mode(slip(-1.0), (Guard(lambda t, x: x[1], +1, stop, "delta1_dot"),)),
    }
    fast = max(np.sqrt(K / I1e), w, C / I1e)
    scale = np.array([1.0, Tp / (C + 1e-300) / 10, Tp / K, Tp / np.sqrt(K * I1e)])
    return HybridSystem(modes, 0.2 / fast, 1e-13 * scale)


def clearance(p: Mapping[str, float]) -> HybridSystem:
    """The 1dof backlash oscillator, state ``(x, v)``: ``m x'' + c x' + k dz(x) = F0 +
    F1 cos(w t)`` with ``dz(x) = x - b`` (x >= b), ``0`` (|x| < b), ``x + b`` (x <= -b)."""
    m, c, k, b = p["m"], p["c"], p["k"], p["b"]
    F0, F1, w = p["F0"], p["F1"], p["omega"]

    def flow(offset: float | None) -> Rhs:
        def rhs(t: float, x: np.ndarray) -> np.ndarray:
            spring = 0.0 if offset is None else k * (x[0] - offset)
            return np.array([x[1], (F0 + F1 * np.cos(w * t) - c * x[1] - spring) / m])
        return rhs

    def go(target: str) -> Action:
        return lambda t, x: (target, x)

    modes = {
        "contact_pos": Mode(flow(b), (Guard(lambda t, x: x[0] - b, -1, go("free"), "x - b"),)),
        "free": Mode(flow(None), (Guard(lambda t, x: x[0] - b, +1, go("contact_pos"), "x - b"),
                                  Guard(lambda t, x: x[0] + b, -1, go("contact_neg"), "x + b"))),
        "contact_neg": Mode(flow(-b), (Guard(lambda t, x: x[0] + b, +1, go("free"), "x + b"),)),
    }
    fast = max(np.sqrt(k / m), w, c / m)
    return HybridSystem(modes, 0.2 / fast, 1e-13 * np.array([b, b * fast]))


def ferri_heck(p: Mapping[str, float]) -> HybridSystem:
    """Ferri & Heck's friction damper (eqs 49-50), state ``(y1, y1_dot, y2, y2_dot)``:
    ``r y1'' + p (y1 - y2) + g = 0``, ``y2'' + 2 zeta y2' + y2 + p (y2 - y1) = f cos(w t)``,
    ``g = +-1`` in slip, the damper held in stick where it carries ``p (y2 - y1)``."""
    r, pp, f, z, w = p["r"], p["p"], p["f"], p["zeta"], p["omega"]

    def slip(t: float, x: np.ndarray, g: float) -> np.ndarray:
        return np.array([x[1], (pp * (x[2] - x[0]) - g) / r, x[3],
                         f * np.cos(w * t) - 2 * z * x[3] - x[2] - pp * (x[2] - x[0])])

    def stick(t: float, x: np.ndarray) -> np.ndarray:
        out = slip(t, x, 0.0)
        out[0] = out[1] = 0.0
        return out

    fast = max(np.sqrt((1 + pp) + pp), np.sqrt(pp / r), w)
    return coulomb_element(slip, stick, lambda t, x: pp * (x[2] - x[0]), 1.0, 1,
                           0.2 / fast, 1e-13)


def hartung(p: Mapping[str, float]) -> HybridSystem:
    """Hartung's absorber (eqs 51-52), state ``(xi1, xi1_dot, xi2, xi2_dot)``:
    ``m xi1'' + c (xi1' - xi2') + (1 + k) xi1 - xi2 = k cos(w t)``,
    ``xi2'' - c (xi1' - xi2') - (xi1 - xi2) = -Ff``, ``Ff = +-rho_s`` in slip; in
    stick body 2 is held and the contact carries ``c (xi1' - xi2') + xi1 - xi2``."""
    m, c, k, rho, w = p["m"], p["c"], p["k"], p["rho_s"], p["omega"]

    def slip(t: float, x: np.ndarray, Ff: float) -> np.ndarray:
        rel = c * (x[1] - x[3]) + (x[0] - x[2])
        return np.array([x[1], (k * np.cos(w * t) - rel - k * x[0]) / m, x[3], rel - Ff])

    def stick(t: float, x: np.ndarray) -> np.ndarray:
        out = slip(t, x, 0.0)
        out[2] = out[3] = 0.0
        return out

    fast = max(np.sqrt((1 + k) / m) + 1.0, w, c * (1 + 1 / m))
    return coulomb_element(slip, stick, lambda t, x: c * (x[1] - x[3]) + x[0] - x[2], rho, 3,
                           0.2 / fast, 1e-13)


# ------------------------------------------------------------ quadrature on samples
def gauss_times(cuts: Sequence[float], piece: float, nodes: int = 16
                ) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on ``[cuts[i], cuts[i+1]]``, each cut into pieces
    of at most ``piece`` seconds: sample a signal there (it is smooth between cuts, e.g.
    between events) and ``weights @ samples`` is its integral over ``[cuts[0], cuts[-1]]``."""
    x, wq = np.polynomial.legendre.leggauss(nodes)
    ts, ws = [], []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if b <= a:
            continue
        k = max(1, int(np.ceil((b - a) / piece)))
        edges = np.linspace(a, b, k + 1)
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            ts.append(lo + (hi - lo) * (x + 1) / 2)
            ws.append((hi - lo) / 2 * wq)
    return np.concatenate(ts), np.concatenate(ws)
