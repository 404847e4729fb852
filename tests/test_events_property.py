"""Property tests of guard-crossing location on random piecewise-linear systems.

What is verified against what
-----------------------------
Random linear systems ``x' = A x + b u(t)``, ``u = U0 + U1 sin(w t)``, with 2-4
states are written as YAML text (numbers enter as exact float parameter
overrides). ``A = S B S^-1`` with ``B`` block-diagonal (oscillatory pairs
``sigma +- i omega`` that are undamped, lightly or well damped, and real
eigenvalues that are zero, slow or fast) and a random well-conditioned ``S``.
One guard ``g = c . x + e u + d`` is shared by two modes ``a`` and ``b`` with
IDENTICAL flow: ``a -> b`` on rising crossings and ``b -> a`` on falling
crossings, so the hybrid trajectory is the plain linear flow and every
crossing of ``g`` is an event (crossings of a continuous function alternate in
direction). Listening with ``direction: either`` in both modes would be the
natural construction too (tested at the end); the rising/falling pair keeps
the property test independent of that.

The reference is independent of the engine (which uses ``expm``): the modal
solution ``x = V q`` from ``numpy.linalg.eig`` with each mode's forced
response integrated in closed form (``phi1(mu, t) = expm1(mu t) / mu``, exact
also at zero eigenvalues and at resonance). Brute force evaluates ``g`` from
it on a grid of 50 001 points over ``[0, 20]`` and counts sign changes.

Asserted:

* no crossing is missed: every brute-force sign change has an engine event of
  the same direction within one grid spacing of its grid interval; the engine
  reports at least as many events as brute force; events the grid cannot
  resolve come in close pairs;
* between consecutive events ``g`` has the sign the last event says;
* every event is located: ``|g_ref(t_event)| <= 1e-10 * S_g`` and the engine's
  own ``guard_value`` too, where the guard scale is
  ``S_g = max_t (sum_i |c_i x_i(t)| + |e u(t)| + |d|)`` over the grid, i.e.
  the size of the terms whose cancellation makes ``g`` zero (an absolute
  tolerance would be meaningless as the random states vary in size, and
  ``max |g|`` would be too lenient for a guard that is a small difference of
  large terms);
* near-tangent double crossings (a level ``eps * |g''| tau^2``, ``eps`` in
  ``1e-3 .. 1e-10``, inside a local maximum or minimum, ``tau`` the fastest
  time scale; the two roots are ``2 sqrt(2 eps) tau`` apart, well inside one
  engine search step of ``tau / 2`` and often inside one grid cell) are both
  found, one on each side of the extremum, at the reference roots;
* a rising-only transition ignores falling crossings: ``a`` (rising only) is
  entered with ``g > 0`` and returns from ``b`` 1 us after each event, so
  every falling crossing is met in ``a``; the events are exactly the
  brute-force rising crossings.

Regression tests at the end (both were found by this file):

* a mode entered through a crossing of a guard that the new mode also listens
  to fires once per crossing, not again at the same instant;
* a crossing that lies (to rounding) on a search-step boundary is found.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, assume, given, note, settings
from hypothesis import strategies as st
from scipy.optimize import brentq, minimize_scalar

import pwsys

T_END = 20.0
N_GRID = 50_001
GRID = np.linspace(0.0, T_END, N_GRID)
DT = GRID[1] - GRID[0]
TOL_G = 1e-10
SETTINGS = settings(max_examples=20,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


# --------------------------------------------------------------------- reference
def _phi1(mu: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``(exp(mu t) - 1) / mu`` (``t`` at ``mu = 0``), elementwise, complex."""
    mu_safe = np.where(mu == 0, 1.0, mu)
    return np.where(mu == 0, t, np.expm1(mu * t) / mu_safe)


class LinearReference:
    """Exact solution of ``x' = A x + b (U0 + U1 sin(w t))``, ``x(0) = x0``, by modes.

    With ``A = V diag(lam) V^-1`` and ``q = V^-1 x``::

        q_k(t) = e^{lam t} q_k(0) + beta_k U0 phi1(lam, t)
                 + beta_k U1 [E(lam, i w, t) - E(lam, -i w, t)] / (2 i)
        E(lam, mu, t) = int_0^t e^{lam (t - s)} e^{mu s} ds = e^{lam t} phi1(mu - lam, t)
    """

    def __init__(self, A, b, U0, U1, w, x0):
        lam, V = np.linalg.eig(np.asarray(A, dtype=float))
        self.lam, self.V = lam, V
        Vinv = np.linalg.inv(V)
        self.q0 = Vinv @ np.asarray(x0, dtype=float)
        self.beta = Vinv @ np.asarray(b, dtype=float)
        self.A, self.b = np.asarray(A, float), np.asarray(b, float)
        self.U0, self.U1, self.w = U0, U1, w
        self.cond = np.linalg.cond(V)

    def u(self, t):
        return self.U0 + self.U1 * np.sin(self.w * np.asarray(t, dtype=float))

    def x(self, t) -> np.ndarray:
        """States at times ``t``, shape ``(n, len(t))`` (cached on the brute-force grid)."""
        if t is GRID:
            if getattr(self, "_x_grid", None) is None:
                self._x_grid = self._x(GRID)
            return self._x_grid
        return self._x(t)

    def _x(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))[None, :]
        lam = self.lam[:, None]
        beta = self.beta[:, None]
        iw = 1j * self.w
        el = np.exp(lam * t)
        forced = (el * _phi1(iw - lam, t) - el * _phi1(-iw - lam, t)) / 2j
        q = el * self.q0[:, None] + beta * self.U0 * _phi1(lam, t) + beta * self.U1 * forced
        return np.real(self.V @ q)

    def xdot(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return self.A @ self.x(t) + self.b[:, None] * self.u(t)[None, :]

    def xddot(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        du = self.U1 * self.w * np.cos(self.w * t)
        return self.A @ self.xdot(t) + self.b[:, None] * du[None, :]


def reference_is_accurate(ref: LinearReference, x0: np.ndarray) -> bool:
    """The modal solution against ``scipy.linalg.expm`` of the input-augmented system
    ``z = [x, 1, sin w t, cos w t]`` at a few times: a nearly defective drawn matrix
    (two eigenvalues a rounding apart) can make the eigenbasis lose digits."""
    n = len(x0)
    M = np.zeros((n + 3, n + 3))
    M[:n, :n] = ref.A
    M[:n, n] = ref.b * ref.U0
    M[:n, n + 1] = ref.b * ref.U1
    M[n + 1, n + 2], M[n + 2, n + 1] = ref.w, -ref.w
    z0 = np.r_[x0, 1.0, 0.0, 1.0]
    for t in (0.7, 5.3, 11.1, 19.9):
        want = (scipy.linalg.expm(M * t) @ z0)[:n]
        got = ref.x(np.array([t]))[:, 0]
        if np.max(np.abs(got - want)) > 1e-11 * (1.0 + np.max(np.abs(want))):
            return False
    return True


class Guard:
    """``g = c . x + e u + d`` evaluated on the reference."""

    def __init__(self, ref: LinearReference, c, e, d):
        self.ref, self.c, self.e, self.d = ref, np.asarray(c, float), float(e), float(d)

    def h(self, t):  # g without the constant
        if t is not GRID:
            t = np.atleast_1d(np.asarray(t, dtype=float))
        return self.c @ self.ref.x(t) + self.e * self.ref.u(t)

    def __call__(self, t):
        return self.h(t) + self.d

    def dh(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return self.c @ self.ref.xdot(t) + self.e * self.ref.U1 * self.ref.w * np.cos(
            self.ref.w * t)

    def ddh(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return self.c @ self.ref.xddot(t) - self.e * self.ref.U1 * self.ref.w ** 2 * np.sin(
            self.ref.w * t)

    def scale(self, t):
        return float(np.max(np.abs(self.c) @ np.abs(self.ref.x(t))
                            + np.abs(self.e * self.ref.u(t)) + abs(self.d)))


# ------------------------------------------------------------------ model text
def model_yaml(n: int, modes: tuple[tuple[str, tuple[str, ...]], ...],
               clock: bool = False) -> str:
    """YAML text of a random system with ``n`` states (numbers come as parameters).

    ``modes`` lists (mode, transitions), each transition a YAML flow mapping
    (the guard ``g`` is a definition); a mode without transitions is terminal.
    With ``clock`` a state ``clk`` with ``clk' = 1`` is appended (it enters no
    other equation).
    """
    names = [f"x{i}" for i in range(n)]
    lines = [f"model: random_pwl_{n}", "parameters:"]
    for i in range(n):
        lines += [f"  a{i}_{j}: 0.5" for j in range(n)]
        lines += [f"  b{i}: 0.5", f"  c{i}: 0.5"]
    lines += [f"  {k}: 0.5" for k in ("e", "d", "U0", "U1", "w")]
    lines.append("states:")
    lines += [f"  {s}: {{}}" for s in names]
    if clock:
        lines.append("  clk: {}")
    lines += ["inputs:", "  u: U0 + U1*sin(w*t)", "definitions:"]
    guard = " + ".join([f"c{i}*x{i}" for i in range(n)] + ["e*u", "d"])
    lines.append(f"  g: {guard}")
    lines.append("flow:")
    for i in range(n):
        rhs = " + ".join([f"a{i}_{j}*x{j}" for j in range(n)] + [f"b{i}*u"])
        lines.append(f"  x{i}: {rhs}")
    if clock:
        lines.append("  clk: 1")
    lines.append(f"initial: {{mode: {modes[0][0]}, time: 0}}")
    lines.append("modes:")
    for mode, rules in modes:
        lines.append(f"  {mode}:")
        if not rules:
            lines.append("    terminal: true")
            continue
        lines.append("    transitions:")
        lines += [f"      - {r}" for r in rules]
    return "\n".join(lines) + "\n"


@functools.cache
def compiled(n: int, modes: tuple[tuple[str, tuple[str, ...]], ...], clock: bool = False):
    """The compiled model (sympy runs once per structure; numbers are overrides)."""
    return pwsys.loads(model_yaml(n, modes, clock))


def simulate_random(sys: dict, modes, mode: str, clock: float | None = None):
    """Run the random system exactly as drawn (parameters are exact float overrides)."""
    note("exact system: " + repr({k: np.asarray(sys[k], dtype=float).tolist()
                                  for k in ("A", "b", "c", "e", "d", "U0", "U1", "w", "x0")}))
    n = len(sys["x0"])
    params = {k: float(sys[k]) for k in ("e", "d", "U0", "U1", "w")}
    for i in range(n):
        params[f"b{i}"], params[f"c{i}"] = float(sys["b"][i]), float(sys["c"][i])
        for j in range(n):
            params[f"a{i}_{j}"] = float(sys["A"][i][j])
    hm = compiled(n, modes, clock is not None).numeric(params)
    x0 = np.r_[sys["x0"], [] if clock is None else [clock]]
    return pwsys.simulate(hm, T_END, x0=x0, mode=mode, t_out=np.array([T_END]))


# ----------------------------------------------------------------- strategies
# Coefficients in [-1, 1]; magnitudes below 1e-6 become exact zeros (no subnormals).
unit = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False).map(
    lambda v: 0.0 if abs(v) < 1e-6 else v)


@st.composite
def linear_systems(draw):
    """A random ``(A, b, U0, U1, w, x0)`` with a controlled spectrum."""
    n = draw(st.integers(2, 4))
    B = np.zeros((n, n))
    i = 0
    while i < n:
        if n - i >= 2 and draw(st.booleans()):
            om = draw(st.floats(0.3, 4.0))
            kind = draw(st.sampled_from(["undamped", "light", "damped"]))
            sig = {"undamped": 0.0,
                   "light": -draw(st.floats(1e-3, 3e-2)),
                   "damped": -draw(st.floats(0.05, 0.5))}[kind]
            B[i:i + 2, i:i + 2] = [[sig, om], [-om, sig]]
            i += 2
        else:
            kind = draw(st.sampled_from(["zero", "slow", "fast"]))
            B[i, i] = {"zero": 0.0,
                       "slow": -draw(st.floats(0.01, 0.2)),
                       "fast": -draw(st.floats(0.5, 3.0))}[kind]
            i += 1
    S = np.eye(n) + 0.6 * np.array(draw(st.lists(unit, min_size=n * n, max_size=n * n))
                                   ).reshape(n, n)
    assume(np.linalg.cond(S) < 30)
    A = S @ B @ np.linalg.inv(S)
    b = np.array(draw(st.lists(unit, min_size=n, max_size=n)))
    x0 = np.array(draw(st.lists(unit, min_size=n, max_size=n)))
    U0 = draw(st.floats(-0.5, 0.5))
    U1 = draw(st.floats(0.2, 1.5))
    w = draw(st.floats(0.2, 4.0))
    return A, b, U0, U1, w, x0


@st.composite
def guarded_systems(draw, tangent: bool | None = None):
    """A system plus a guard; ``tangent`` puts the level just inside a local extremum."""
    A, b, U0, U1, w, x0 = draw(linear_systems())
    n = len(x0)
    c = np.array(draw(st.lists(unit, min_size=n, max_size=n)))
    assume(np.linalg.norm(c) > 0.1)
    e = draw(st.sampled_from([0.0, 1.0])) * draw(unit)
    try:
        ref = LinearReference(A, b, U0, U1, w, x0)
    except np.linalg.LinAlgError:  # a repeated eigenvalue drawn: no eigenbasis for the reference
        assume(False)
    assume(ref.cond < 1e6)
    assume(reference_is_accurate(ref, x0))
    gd = Guard(ref, c, e, 0.0)
    h = gd.h(GRID)
    span = float(np.ptp(h))
    assume(span > 1e-3)
    if tangent is None:
        tangent = draw(st.booleans())
    extremum = None
    if not tangent:
        # A level among the guard's values, nudged off the grid samples: a level equal to a
        # sample puts the crossing exactly on a grid point, and grid points at multiples of
        # 0.3125 s are search-step boundaries (that coincidence is the xfail test below).
        q = draw(st.floats(0.05, 0.95))
        nudge = draw(st.floats(1e-7, 1e-5)) * draw(st.sampled_from([1.0, -1.0]))
        d = -float(np.quantile(h, q)) + nudge * span
    else:
        sign = draw(st.sampled_from([1.0, -1.0]))  # +1: local max, -1: local min
        s = sign * h
        inner = np.flatnonzero((s[1:-1] > s[:-2]) & (s[1:-1] >= s[2:])) + 1
        inner = inner[(GRID[inner] > 0.5) & (GRID[inner] < T_END - 0.5)]
        assume(len(inner) > 0)
        k = inner[draw(st.integers(0, len(inner) - 1))]
        res = minimize_scalar(lambda t: -sign * gd.h(t)[0], bounds=(GRID[k - 1], GRID[k + 1]),
                              method="bounded", options={"xatol": 1e-13})
        t_star = float(res.x)
        curv = abs(float(gd.ddh(t_star)[0]))
        assume(curv > 1e-6 * span)
        # Depth below the extremum: the two roots lie +- sqrt(2 eps) tau apart, tau the
        # fastest time scale (the engine's search step is tau / 2).
        tau = 1.0 / max(np.max(np.abs(ref.lam)), w)
        eps = 10.0 ** -draw(st.floats(3.0, 10.0))
        depth = eps * curv * tau ** 2
        level = float(gd.h(t_star)[0]) - sign * depth
        d = -level
        extremum = (t_star, sign, depth, curv)
    guard = Guard(ref, c, e, d)
    g0 = float(guard(0.0)[0])
    S_g = guard.scale(GRID)
    assume(abs(g0) > 1e-6 * S_g)
    return dict(A=A, b=b, U0=U0, U1=U1, w=w, x0=x0, c=c, e=e, d=d, ref=ref, guard=guard,
                S_g=S_g, extremum=extremum)


def brute_crossings(gv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grid intervals ``[k, k+1]`` where ``g`` changes sign, and the direction (+1 rising)."""
    s = np.sign(gv)
    for k in np.flatnonzero(s == 0):  # a zero carries the previous sign (a touch is no crossing)
        if k > 0:
            s[k] = s[k - 1]
    idx = np.flatnonzero(s[:-1] * s[1:] < 0)
    return idx, s[idx + 1]


ALTERNATING = (("a", ("{to: b, guard: g, direction: rising}",)),
               ("b", ("{to: a, guard: g, direction: falling}",)))


def run_alternating(sys: dict) -> pwsys.Trajectory:
    g0 = float(sys["guard"](0.0)[0])
    return simulate_random(sys, ALTERNATING, mode="a" if g0 < 0 else "b")


def check_located(sys: dict, transitions: list[pwsys.Transition]) -> float:
    """Residuals of the events on the reference; returns the max relative residual."""
    if not transitions:
        return 0.0
    te = np.array([tr.t for tr in transitions])
    rel = np.abs(sys["guard"](te)) / sys["S_g"]
    assert np.all(rel <= TOL_G), f"guard residual {rel.max():.3g} at t={te[rel.argmax()]}"
    own = np.array([abs(tr.guard_value) for tr in transitions]) / sys["S_g"]
    assert np.all(own <= TOL_G)
    return float(rel.max())


# ---------------------------------------------------------------------- tests
@SETTINGS
@given(sys=guarded_systems())
def test_no_missed_crossing_and_located(sys):
    traj = run_alternating(sys)
    assert traj.status == "completed", traj.message
    guard = sys["guard"]
    gv = guard(GRID)
    idx, dirs = brute_crossings(gv)
    te = traj.event_times
    edir = np.array([1.0 if tr.direction == "rising" else -1.0 for tr in traj.transitions])
    # Transitions alternate a -> b (rising) and b -> a (falling).
    assert np.all(edir[1:] * edir[:-1] < 0)
    assert len(te) >= len(idx)
    used = np.zeros(len(te), dtype=bool)
    for k, s in zip(idx, dirs, strict=True):
        lo, hi = GRID[k] - DT, GRID[k + 1] + DT
        cand = np.flatnonzero((te >= lo) & (te <= hi) & (edir == s) & ~used)
        assert cand.size, (f"missed a {'rising' if s > 0 else 'falling'} crossing in "
                           f"[{GRID[k]:.6f}, {GRID[k + 1]:.6f}]")
        used[cand[0]] = True
    # Events the grid cannot see come in close pairs (double crossings within a grid cell).
    for j in np.flatnonzero(~used):
        others = np.delete(te, j)
        assert others.size and np.min(np.abs(others - te[j])) <= 2 * DT
    assert (~used).sum() % 2 == 0
    # Between events g has the sign the last event says; before the first, the opposite.
    S_g = sys["S_g"]
    if len(te):
        assert gv[0] * edir[0] < 0
        mids = 0.5 * (te[:-1] + te[1:])
        if mids.size:
            assert np.all(guard(mids) * edir[:-1] > -1e-12 * S_g)
        tail = 0.5 * (te[-1] + T_END)
        assert float(guard(tail)[0]) * edir[-1] > -1e-12 * S_g
    check_located(sys, traj.transitions)


@SETTINGS
@given(sys=guarded_systems(tangent=True))
def test_near_tangent_double_crossing(sys):
    traj = run_alternating(sys)
    assert traj.status == "completed", traj.message
    t_star, sign, depth, curv = sys["extremum"]
    guard = sys["guard"]
    half = np.sqrt(2.0 * depth / curv)  # half-distance of the two roots (quadratic model)
    width = 2.0 * half
    # The reference has one root on each side of the extremum within +- width (where the
    # quadratic model holds: g = -3 depth at +- width).
    assert float(guard(t_star)[0]) * sign > 0
    assume(float(guard(t_star - width)[0]) * sign < 0)
    assume(float(guard(t_star + width)[0]) * sign < 0)
    local = np.linspace(t_star - width, t_star + width, 4001)
    assume(len(brute_crossings(guard(local))[0]) == 2)
    r1 = brentq(lambda t: guard(t)[0], t_star - width, t_star, xtol=1e-15)
    r2 = brentq(lambda t: guard(t)[0], t_star, t_star + width, xtol=1e-15)
    te = traj.event_times
    near = te[(te > t_star - width) & (te < t_star + width)]
    assert len(near) == 2, f"found {len(near)} events near the extremum at {t_star}"
    assert near[0] < t_star < near[1]
    dirs = [tr.direction for tr in traj.transitions
            if t_star - width < tr.t < t_star + width]
    assert dirs == (["rising", "falling"] if sign > 0 else ["falling", "rising"])
    # Time accuracy: the slope at the roots is ~ sqrt(2 depth curv).
    slope = np.sqrt(2.0 * depth * curv)
    t_tol = 1e-10 * sys["S_g"] / slope + 1e-12
    assert abs(near[0] - r1) <= t_tol and abs(near[1] - r2) <= t_tol
    check_located(sys, traj.transitions)


DELAY = 1e-6  # s spent in mode b after each rising crossing
RISING_ONLY = (("pre", ("{to: a, guard: clk, direction: rising}",)),
               ("a", ("{to: b, guard: g, direction: rising, reset: {clk: 0}}",)),
               ("b", (f"{{to: a, guard: clk - {DELAY!r}, direction: rising}}",)))


@SETTINGS
@given(sys=guarded_systems(tangent=False))
def test_rising_only_skips_falling(sys):
    """``a -> b`` on rising crossings only; ``b`` returns to ``a`` after ``DELAY`` s.

    ``a`` is entered at ``t = 0.01`` (from ``pre``, on a clock) with ``g > 0``,
    so a falling crossing comes first and has to pass; ``b`` does not listen
    to ``g``, so every falling crossing is met in ``a`` and must pass too.
    """
    guard = sys["guard"]
    t_in = 0.01
    if float(guard(t_in)[0]) < 0:  # flip the guard: g > 0 when a is entered
        c, e, d = -sys["c"], -sys["e"], -sys["d"]
        guard = Guard(sys["ref"], c, e, d)
        sys = {**sys, "c": c, "e": e, "d": d, "guard": guard}
    gv = guard(GRID)
    idx, dirs = brute_crossings(gv)
    idx, dirs = idx[GRID[idx] > t_in + DT], dirs[GRID[idx] > t_in + DT]
    assume(idx.size == 0 or np.min(np.diff(np.r_[t_in, GRID[idx], T_END])) > 1e-4)
    traj = simulate_random(sys, RISING_ONLY, mode="pre", clock=-t_in)
    assert traj.status == "completed", traj.message
    trs = traj.transitions
    assert trs and trs[0].source == "pre" and abs(trs[0].t - t_in) < 1e-12
    ab = [tr for tr in trs if tr.source == "a"]
    ba = [tr for tr in trs if tr.source == "b"]
    assert len(ba) in (len(ab), len(ab) - 1)
    te = np.array([tr.t for tr in ab])
    rising = idx[dirs > 0]
    # Every brute-force rising crossing fired ...
    for k in rising:
        assert np.any((te >= GRID[k] - DT) & (te <= GRID[k + 1] + DT)), (
            f"missed a rising crossing in [{GRID[k]:.6f}, {GRID[k + 1]:.6f}]")
    assert len(te) >= len(rising)  # more only for pairs hidden inside one grid cell
    # ... and only rising crossings fired: g' >= 0 at each event and g > 0 just after.
    S_g = sys["S_g"]
    for tr in ab:
        assert tr.direction == "rising"
        assert float(guard.dh(tr.t)[0]) > -1e-12 * S_g
    for tr in ba:
        assert float(guard(tr.t)[0]) > -1e-12 * S_g
    check_located(sys, ab)


# ------------------------------------- a crossing fires once, not again in the new mode
OSC = """
model: osc
parameters: {w0: 2.0, lev: 0.5}
states: {x: {}, v: {}}
flow: {x: v, v: -w0**2*x}
initial: {mode: a, time: 0, state: {x: 1, v: 0}}
modes:
  a:
    transitions:
      - {to: b, guard: x - lev, direction: DIR}
  b:
    transitions:
      - {to: a, guard: x - lev, direction: DIR}
"""


@pytest.mark.parametrize("direction", ["either", "rising", "falling"])
def test_same_guard_in_both_modes_fires_once_per_crossing(direction):
    traj = pwsys.simulate(pwsys.loads(OSC.replace("DIR", direction)), 10.0)
    assert traj.status == "completed", traj.message
    # x = cos(2t) crosses 0.5 falling at pi/6 + k pi and rising at 5 pi/6 + k pi: one
    # transition per wanted crossing, never two at one instant.
    falling = np.pi / 6 + np.pi * np.arange(4)
    rising = 5 * np.pi / 6 + np.pi * np.arange(3)
    want = {"either": np.sort(np.r_[falling, rising]), "rising": rising,
            "falling": falling}[direction]
    want = want[want <= 10.0]
    if direction == "rising":
        # x(0) = 1 puts the rising guard x - lev = 0.5 beyond zero on its firing side:
        # the initial state lies outside mode a, so the guard fires at t0 (README rule).
        want = np.r_[0.0, want]
    np.testing.assert_allclose(traj.event_times, want, atol=1e-12)


# ------------------------------------------------ a crossing on a search-step boundary
STEP_BOUNDARY = """
model: step_boundary
parameters:
  a11: 0.0023586657118369104
  a12: -0.01777097661095399
  a21: 0.016903770934831194
  a22: -0.12735866571183693
  lev: 10.0
states: {x1: {}, x2: {}}
flow:
  x1: a11*x1 + a12*x2
  x2: a21*x1 + a22*x2
initial: {mode: a, time: 0, state: {x1: 0, x2: -1}}
modes:
  a:
    transitions: [{to: b, guard: x2 + lev, direction: rising}]
  b:
    terminal: true
"""


def test_crossing_on_a_search_step_boundary_is_found():
    # x2 rises monotonically from -1 (eigenvalues 0 and -1/8); the threshold is the engine's
    # own sample of x2 at t = 1.25 = 4 h (h = t_end / 64 = 0.3125 s).
    model = pwsys.loads(STEP_BOUNDARY)
    probe = pwsys.simulate(model.numeric({"lev": 10.0}), 20.0, t_out=np.array([1.25]))
    lev = -float(probe["x2"][0])
    run = pwsys.simulate(model.numeric({"lev": lev}), 20.0)
    assert [tr.target for tr in run.transitions] == ["b"]
    assert abs(run.transitions[0].t - 1.25) < 1e-12
