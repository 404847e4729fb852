"""Periodic steady states by shooting, checked against what the shooting did not compute.

* the hand-written driveline (``tests/reference.py``, solve_ivp at rtol 1e-12)
  started on the orbit's point comes back to it after one period (periodicity
  by an independent integrator), with the orbit's transitions at the orbit's
  times; on random parameters (hypothesis) the orbit statistics -- max and
  min (at the reference's own zeros of the derivative, solve_ivp events),
  mean and rms (Gauss-Legendre on the reference's dense output) -- of states
  and outputs agree with it to ~1e-10 of the signal's size; and the pwsys
  re-simulation of the period, sampled densely and refined around its best
  sample, has the same extrema (the statistics never under-report a peak);
* the regression of the old kernel's missed extremum: driveline Tp = 400 N m,
  f = 4.5 Hz, ``max delta2 = 0.4466779926069`` (the reference's value);
* a long plain simulation (300 periods from rest) ends on the orbit;
* the saltation Jacobian of a period equals central finite differences;
* pure stick: eq (9) for max/min/mean/rms of delta2, the Floquet multipliers
  ``exp(lambda T)`` of eq (8), from rest and from a neighbouring orbit;
* continuation: from a nearby orbit (a ``PeriodicOrbit``, an ``OrbitGuess`` or
  ``(x0, mode)``) the search lands on the orbit found from rest, also across a
  change of structure (stick-slip guess, pure-stick orbit and the reverse);
* the paper's reported behaviour (Sections 6.2 and 6.3), an honest "not
  periodic", a period-2 orbit with its closed-form switching level.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference as ref
from helpers import MODELS, load_model
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

import pwsys

SIGNALS = ("delta2", "delta2_dot", "delta1_dot", "Tf", "Gamma")


def driveline() -> pwsys.CompiledModel:
    return load_model("driveline")


def gamma_rate(p: dict, system: ref.HybridSystem):
    """d Gamma / dt (eq 29) along the flow of each mode of the reference."""
    I1, I2, C, K, w = p["I1"], p["I2"], p["C"], p["K"], 2 * np.pi * p["f"]

    def rate(mode: str, t: float, x: np.ndarray) -> float:
        acc = system.modes[mode].rhs(t, x)[3]
        return (I2 * (p["Tp"] * w * np.cos(w * t) - C * acc) + I1 * K * x[3]) / (I1 + I2)

    return rate


def reference_orbit(orbit: pwsys.PeriodicOrbit) -> tuple[ref.Run, dict]:
    """The reference over the orbit's span from its point, and its statistics."""
    p = orbit.parameters
    system = ref.driveline(p)
    gamma = system.gamma  # type: ignore[attr-defined]
    zeros = {"delta2": lambda m, t, x: x[3],
             "delta2_dot": lambda m, t, x: system.modes[m].rhs(t, x)[3],
             "delta1_dot": lambda m, t, x: system.modes[m].rhs(t, x)[1],
             "Gamma": gamma_rate(p, system)}
    run = system.run(orbit.t0, orbit.t0 + orbit.period, orbit.x0, orbit.mode0, zeros=zeros)
    signals = {
        "delta2": lambda m, t, x: x[2], "delta2_dot": lambda m, t, x: x[3],
        "delta1_dot": lambda m, t, x: x[1], "Gamma": lambda m, t, x: gamma(t, x),
        "Tf": lambda m, t, x: {"stick": gamma(t, x), "slip_pos": p["Tsf"],
                               "slip_neg": -p["Tsf"]}[m],
    }
    piece = 2.5 * system.h_max  # half a radian of the fastest time scale
    moments = run.mean_rms(signals, piece)
    stats = {}
    for name, fn in signals.items():
        mx, mn = run.extremes(fn, "Gamma" if name == "Tf" else name)
        stats[name] = (mx, mn, *moments[name])
    return run, stats


def check_against_reference(orbit: pwsys.PeriodicOrbit, tol: float = 1e-10) -> ref.Run:
    run, stats = reference_orbit(orbit)
    # Periodic under an independent integrator (delta1 is cyclic: left out).
    assert run.final_mode == orbit.mode0
    scale = 1.0 + np.abs(orbit.x0)
    assert np.all(np.abs(run.final_state - orbit.x0)[1:] <= 1e-9 * scale[1:])
    assert [(e.source, e.target) for e in run.events] == \
        [(t.source, t.target) for t in orbit.transitions]
    if run.events:
        assert np.max(np.abs(run.times - [t.t for t in orbit.transitions])) <= 1e-10
    for name, (mx, mn, mean, rms) in stats.items():
        got = orbit.outputs[name]
        size = 1.0 + max(abs(mx), abs(mn))
        for stat, want in (("max", mx), ("min", mn), ("mean", mean), ("rms", rms)):
            assert abs(getattr(got, stat) - want) <= tol * size, (name, stat, got, want)
    return run


def dense_extrema(model, orbit: pwsys.PeriodicOrbit, name: str, samples: int = 8001
                  ) -> tuple[float, float]:
    """Max and min of a signal over the re-simulated period, by exact samples only.

    Dense samples (and samples at and just before every event: the right limit, in
    the mode entered, and the left limit), then
    every local extremum of the samples within 0.5% of the signal's range of the
    best one (the samples miss a peak by far less) refined twice by 401 samples
    across its two neighbouring intervals.
    """
    t0, t1 = orbit.t0, orbit.t0 + orbit.period
    ev = np.array([tr.t for tr in orbit.transitions])
    grid = np.unique(np.r_[np.linspace(t0, t1, samples), ev, ev - 1e-12 * max(1.0, t1)
                           ].clip(t0, t1))

    def values(t: np.ndarray) -> np.ndarray:
        return pwsys.simulate(model, t[-1], params=orbit.parameters, t0=t0, x0=orbit.x0,
                              mode=orbit.mode0, t_out=t)[name]

    y = values(grid)
    out = []
    for sign in (1.0, -1.0):
        s = sign * y
        band = 5e-3 * (np.ptp(s) + 1e-300)
        pad = np.r_[-np.inf, s, -np.inf]
        peaks = np.flatnonzero((pad[1:-1] >= pad[:-2]) & (pad[1:-1] >= pad[2:])
                               & (s >= s.max() - band))
        best = float(s.max())
        for k in peaks[np.argsort(-s[peaks])][:12]:
            lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
            for _ in range(2):
                fine = np.linspace(lo, hi, 401)
                v = sign * values(fine)
                j = int(np.argmax(v))
                best = max(best, float(v[j]))
                lo, hi = fine[max(j - 1, 0)], fine[min(j + 1, 400)]
        out.append(sign * best)
    return out[0], out[1]


# ------------------------------------------------------------------- references
def test_the_old_kernels_missed_extremum() -> None:
    """Driveline Tp = 400, f = 4.5: the orbit's max delta2 is 0.4466779926069 (the value
    the reference and dense sampling give; the old kernel was off by ~1e-5)."""
    orbit = pwsys.steady_state(driveline(), params={"f": 4.5, "Tp": 400.0})
    assert orbit.converged and orbit.periods == 1 and len(orbit.transitions) == 6
    assert abs(orbit.outputs["delta2"].max - 0.4466779926069) <= 1e-12
    check_against_reference(orbit)
    mx, mn = dense_extrema(driveline(), orbit, "delta2")
    assert abs(mx - 0.4466779926069) <= 1e-12 and abs(mn - orbit.outputs["delta2"].min) < 1e-12


@pytest.mark.slow
@settings(max_examples=8)  # (tests/test_statistics_dense.py samples every model as well)
@example(f=2.0, Tsf=293.171875, ratio=0.02, Tp=200.0)  # peaks of a 500 rad/s slip ringing
@given(f=st.floats(2.0, 14.0), Tsf=st.floats(150.0, 450.0), ratio=st.floats(0.02, 0.5),
       Tp=st.floats(200.0, 450.0))
def test_orbit_statistics_match_the_reference(f: float, Tsf: float, ratio: float,
                                              Tp: float) -> None:
    params = {"f": f, "Tsf": Tsf, "I2": ratio * 0.2, "Tp": Tp}
    orbit = pwsys.steady_state(driveline(), params=params, max_periods=40)
    assume(orbit.converged)
    run = check_against_reference(orbit)
    assume(run.min_guard_margin() > 1e-5)  # (grazing orbits are compared above anyway)
    for name in ("delta2", "delta2_dot"):
        mx, mn = dense_extrema(driveline(), orbit, name)
        got = orbit.outputs[name]
        size = 1.0 + max(abs(mx), abs(mn))
        assert got.max >= mx - 1e-12 * size and got.min <= mn + 1e-12 * size, name
        assert abs(got.max - mx) <= 1e-10 * size and abs(got.min - mn) <= 1e-10 * size, name


@pytest.mark.parametrize("f", [2.6, 4.0, 5.3, 7.0, 10.0, 19.0, 25.0])
def test_orbits_across_regimes_match_the_reference(f: float) -> None:
    """Long slips, a stop that touches zero, two slips per cycle, pure stick."""
    orbit = pwsys.steady_state(driveline(), params={"f": f})
    assert orbit.converged and orbit.method == "shooting" and orbit.periods == 1
    check_against_reference(orbit)


def test_energy_and_power_statistics_are_exact() -> None:
    """Quadratic outputs (energy, power): mean and rms equal Gauss-Legendre sums of the
    re-simulated orbit's exact samples between events; max/min its dense extrema."""
    orbit = pwsys.steady_state(driveline(), params={"f": 7.0})
    t0, t1 = orbit.t0, orbit.t0 + orbit.period
    cuts = np.r_[t0, [tr.t for tr in orbit.transitions], t1]
    ts, ws = ref.gauss_times(cuts, 2e-4)
    run = pwsys.simulate(driveline(), t1, params={"f": 7.0}, t0=t0, x0=orbit.x0,
                         mode=orbit.mode0, t_out=ts)
    for name in ("energy", "power_in", "power_loss"):
        y = run[name]
        got = orbit.outputs[name]
        size = 1.0 + max(abs(got.max), abs(got.min))
        assert abs(got.mean - ws @ y / (t1 - t0)) <= 1e-10 * size, name
        assert abs(got.rms - np.sqrt(ws @ y**2 / (t1 - t0))) <= 1e-10 * size, name
        mx, mn = dense_extrema(driveline(), orbit, name)
        assert abs(got.max - mx) <= 1e-10 * size and abs(got.min - mn) <= 1e-10 * size, name


def _driveline_with(name: str, expression: str) -> pwsys.CompiledModel:
    text = (MODELS / "driveline.yaml").read_text(encoding="utf-8")
    anchor = "  Gamma: {value: Gamma, unit: N m}\n"
    text = text.replace(anchor, f"{anchor}  {name}: {expression}\n", 1)
    assert f"{name}: {expression}" in text
    return pwsys.loads(text, f"driveline_{name}.yaml")


@pytest.mark.parametrize(("name", "expression", "tol"), [
    ("work", "Tf*delta2", 1e-10),            # a quadratic form in stick, affine in slip
    ("speed_abs", "abs(delta2_dot)", 1e-6),  # neither: statistics from dense samples
])
def test_statistics_of_outputs_of_other_kinds(name: str, expression: str, tol: float) -> None:
    model = _driveline_with(name, expression)
    for f in (5.6, 30.0):
        orbit = pwsys.steady_state(model, params={"f": f})
        assert orbit.converged
        t0, t1 = orbit.t0, orbit.t0 + orbit.period
        cuts = np.r_[t0, [tr.t for tr in orbit.transitions], t1]
        ts, ws = ref.gauss_times(cuts, 2e-4)
        run = pwsys.simulate(model, t1, params={"f": f}, t0=t0, x0=orbit.x0,
                             mode=orbit.mode0, t_out=ts)
        y = run[name]
        got = orbit.outputs[name]
        size = 1.0 + max(abs(got.max), abs(got.min))
        assert abs(got.mean - ws @ y / (t1 - t0)) <= tol * size
        mx, mn = dense_extrema(model, orbit, name)
        assert abs(got.max - mx) <= tol * size
        if name != "speed_abs":  # (a kink's minimum: the refinement above is one-sided)
            assert abs(got.min - mn) <= tol * size
            assert got.max >= mx - 1e-12 * size and got.min <= mn + 1e-12 * size


# -------------------------------------------------------------- plain integration
@pytest.mark.parametrize("f", [4.0, 7.0, 10.0, 25.0])
def test_shooting_matches_long_plain_simulation(f: float) -> None:
    orbit = pwsys.steady_state(driveline(), params={"f": f})
    assert orbit.converged and orbit.method == "shooting" and orbit.periods == 1
    T = orbit.forcing_period
    run = pwsys.simulate(driveline(), 300 * T, params={"f": f}, t_out=np.array([300 * T]))
    assert run.completed
    act = [orbit.state_names.index(s) for s in orbit.active_states]
    assert "delta1" not in orbit.active_states
    assert np.allclose(run.final_state[act], orbit.x0[act], rtol=1e-8, atol=1e-9)
    last = [tr for tr in run.transitions if tr.t >= 299 * T]
    assert [(tr.source, tr.target) for tr in last] == [
        (tr.source, tr.target) for tr in orbit.transitions]
    for a, b in zip(last, orbit.transitions, strict=True):
        assert abs((a.t - 299 * T) - (b.t - orbit.t0)) <= 1e-8


def test_jacobian_matches_finite_differences() -> None:
    nm = driveline().numeric({"f": 7})
    orbit = pwsys.steady_state(nm)
    T = orbit.forcing_period
    run = pwsys.simulate(nm, T, x0=orbit.x0, mode=orbit.mode0, sensitivity=True)
    J = run.jacobian
    assert J.shape == (4, 4)
    for j in (2, 3):  # perturb delta2 and delta2_dot (stick at t0: delta1_dot is held)
        e = 1e-6 * max(1.0, abs(orbit.x0[j]))
        xp, xm = orbit.x0.copy(), orbit.x0.copy()
        xp[j] += e
        xm[j] -= e
        fp = pwsys.simulate(nm, T, x0=xp, mode=orbit.mode0).final_state
        fm = pwsys.simulate(nm, T, x0=xm, mode=orbit.mode0).final_state
        fd = (fp - fm) / (2 * e)
        assert np.allclose(J[:, j], fd, rtol=1e-4, atol=1e-4 * np.abs(J).max())
    # The Floquet multipliers are the eigenvalues of its active block.
    act = [orbit.state_names.index(s) for s in orbit.active_states]
    mults = np.linalg.eigvals(J[np.ix_(act, act)])
    assert np.allclose(np.sort(np.abs(mults)), np.sort(np.abs(orbit.floquet_multipliers)),
                       rtol=1e-8, atol=1e-12)
    assert orbit.stable == bool(np.all(np.abs(mults) < 1))


# ------------------------------------------------------------------- pure stick
def eq9(p: dict, f: float) -> tuple[float, float]:
    I1, I2, I3, C, K, Tm, Tp = (p[k] for k in ("I1", "I2", "I3", "C", "K", "Tm", "Tp"))
    Ieq = I3 * (I1 + I2) / (I1 + I2 + I3)
    w = 2 * np.pi * f
    return Tm / K, Tp * I3 / (I1 + I2 + I3) / np.hypot(K - Ieq * w**2, C * w)


def test_pure_stick_orbit_matches_eq9() -> None:
    f = 25.0
    p = driveline().defaults
    orbit = pwsys.steady_state(driveline(), params={"f": f})
    assert orbit.converged and orbit.transitions_per_period == 0 and orbit.sequence == ()
    assert orbit.mode_fraction["stick"] == pytest.approx(1.0)
    mean, amp = eq9(p, f)
    d2 = orbit.outputs["delta2"]
    assert d2.max == pytest.approx(mean + amp, rel=1e-10)
    assert d2.min == pytest.approx(mean - amp, rel=1e-10)
    assert d2.mean == pytest.approx(mean, rel=1e-10)
    assert d2.rms == pytest.approx(np.sqrt(mean**2 + amp**2 / 2), rel=1e-10)
    # Floquet multipliers of the stick mode: exp(lambda T), lambda the roots of
    # Ieq s^2 + C s + K = 0 (delta1_dot is held in stick and left out).
    I1, I2, I3 = p["I1"], p["I2"], p["I3"]
    lam = np.roots([I3 * (I1 + I2) / (I1 + I2 + I3), p["C"], p["K"]])
    assert orbit.active_states == ("delta2", "delta2_dot")
    assert np.allclose(np.sort(np.abs(orbit.floquet_multipliers)),
                       np.sort(np.abs(np.exp(lam / f))), rtol=1e-9)
    assert orbit.stable


@pytest.mark.parametrize("f_prev, f", [(24.0, 25.0), (18.0, 30.0), (14.0, 25.0)])
def test_a_guess_lands_on_the_pure_stick_orbit(f_prev: float, f: float) -> None:
    """From a neighbouring pure-stick orbit, and from a stick-slip orbit (14 Hz), the
    search ends on the eq (9) orbit."""
    prev = pwsys.steady_state(driveline(), params={"f": f_prev})
    assert (prev.transitions_per_period == 0) == (f_prev != 14.0)
    orbit = pwsys.steady_state(driveline(), params={"f": f}, guess=prev)
    assert orbit.converged and orbit.residual <= 1e-10 and not orbit.transitions
    mean, amp = eq9(driveline().defaults, f)
    assert orbit.outputs["delta2"].max == pytest.approx(mean + amp, rel=1e-10)
    cold = pwsys.steady_state(driveline(), params={"f": f})
    act = [orbit.state_names.index(s) for s in cold.active_states]
    assert np.allclose(orbit.x0[act], cold.x0[act], rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("kind", ["orbit", "OrbitGuess", "tuple"])
@pytest.mark.parametrize(("f_prev", "f"), [(1.8, 2.0), (25.0, 14.0), (11.0, 11.3),
                                           (7.0, 7.2), (2.4, 2.5)])
def test_continuation_lands_on_the_cold_orbit(kind: str, f_prev: float, f: float) -> None:
    prev = pwsys.steady_state(driveline(), params={"f": f_prev})
    guess = {"orbit": prev, "OrbitGuess": pwsys.OrbitGuess(prev.x0, prev.mode0),
             "tuple": (prev.x0, prev.mode0)}[kind]
    orbit = pwsys.steady_state(driveline(), params={"f": f}, guess=guess)
    cold = pwsys.steady_state(driveline(), params={"f": f})
    assert orbit.converged and cold.converged
    assert orbit.periods_integrated == 0  # a guess starts without a warm-up
    assert orbit.sequence == cold.sequence and orbit.transitions_per_period > 0
    for a, b in zip(orbit.transitions, cold.transitions, strict=True):
        assert abs(a.t - b.t) <= 1e-10
    for name in ("delta2", "Tf", "delta1_dot"):
        assert orbit.outputs[name].max == pytest.approx(cold.outputs[name].max, rel=1e-9)


def test_a_guess_with_the_wrong_size_is_refused() -> None:
    with pytest.raises(ValueError, match="4 states"):
        pwsys.steady_state(driveline(), guess=(np.zeros(3), "stick"))
    with pytest.raises(KeyError, match="no mode"):
        pwsys.steady_state(driveline(), guess=(np.zeros(4), "glide"))


# ------------------------------------------------------------- paper behaviour
def _orbit(**params: float) -> pwsys.PeriodicOrbit:
    orbit = pwsys.steady_state(driveline(), params=params)
    assert orbit.converged, orbit.message
    return orbit


def _slips(orbit: pwsys.PeriodicOrbit) -> float:
    return orbit.entries_per_period("slip_pos") + orbit.entries_per_period("slip_neg")


def test_paper_tsf_slips_per_cycle_at_10hz() -> None:
    """Fig 15a: at 10 Hz, Tsf = 250 N m gives 2 slips per cycle, 450 N m gives 1."""
    assert _slips(_orbit(f=10, Tsf=250)) == 2
    assert _slips(_orbit(f=10, Tsf=450)) == 1


def test_paper_negative_slip_disappears_with_large_i2() -> None:
    """Fig 12: at 7 Hz the negative slip disappears when I2 = 0.4 I1."""
    assert _orbit(f=7, I2=0.1 * 0.2).mode_fraction["slip_neg"] > 0
    heavy = _orbit(f=7, I2=0.4 * 0.2)
    assert heavy.mode_fraction["slip_neg"] == 0 and heavy.entries_per_period("slip_neg") == 0
    assert heavy.mode_fraction["slip_pos"] > 0
    assert sum(heavy.mode_fraction.values()) == pytest.approx(1.0, abs=1e-12)


def test_paper_light_secondary_inertia_stops_more_than_twice() -> None:
    """Fig 11b/d: with I2/I1 = 0.01 the clutch stops more than twice per cycle at 7 Hz."""
    orbit = _orbit(f=7, I2=0.01 * 0.2)
    assert orbit.entries_per_period("stick") > 2
    check_against_reference(orbit)


def test_not_periodic_is_reported_honestly() -> None:
    orbit = pwsys.steady_state(driveline(), params={"f": 12}, n_max=1, max_periods=3,
                               max_newton=1, tol=1e-14)
    assert not orbit.converged and orbit.method == "none" and orbit.periods is None
    assert orbit.period is None and orbit.stable is None
    assert "no periodic orbit" in orbit.message


ALTERNATOR = """
model: alternator
description: >
  Relaxes towards +1 for one forcing period, then towards -1 for the next (a
  clock state p counts the period), so the steady state has period 2.
parameters: {w: 6.283185307179586}
states: {x: , p: }
inputs: {s: sin(w*t)}
modes:
  up:
    flow: {x: 1 - x, p: 1}
    transitions: [{to: down, guard: p - 1, direction: rising, reset: {p: 0}}]
  down:
    flow: {x: -1 - x, p: 1}
    transitions: [{to: up, guard: p - 1, direction: rising, reset: {p: 0}}]
initial: {mode: up, state: {p: 0}}
"""


def test_period_two_orbit_is_detected() -> None:
    orbit = pwsys.steady_state(pwsys.loads(ALTERNATOR))
    assert orbit.converged and orbit.periods == 2, orbit.message
    assert orbit.period == pytest.approx(2.0, rel=1e-15)
    assert orbit.transitions_per_period == 1.0
    # Switching at x = +-a with a = (1 - e^-1) / (1 + e^-1) = tanh(1/2) (closed form).
    a = np.tanh(0.5)
    assert orbit.outputs["x"].max == pytest.approx(a, abs=1e-12)
    assert orbit.outputs["x"].min == pytest.approx(-a, abs=1e-12)
    assert orbit.outputs["x"].mean == pytest.approx(0.0, abs=1e-12)
    # Multipliers: x contracts by e^-1 per period (e^-2 per orbit); p is reset each period.
    assert np.abs(orbit.floquet_multipliers).max() == pytest.approx(np.exp(-2), rel=1e-9)
    assert orbit.stable
    # Run again from its point: back after two periods, not after one.
    run = pwsys.simulate(pwsys.loads(ALTERNATOR), orbit.t0 + 2.0, t0=orbit.t0, x0=orbit.x0,
                         mode=orbit.mode0, t_out=np.array([orbit.t0 + 1.0, orbit.t0 + 2.0]))
    assert abs(run.x[1, 0] - orbit.x0[0]) <= 1e-12 and abs(run.x[0, 0] + orbit.x0[0]) <= 1e-12


def test_orbit_document() -> None:
    orbit = _orbit(f=7)
    doc = orbit.as_dict()
    assert doc["converged"] and doc["periods"] == 1 and doc["period"] == orbit.period
    assert doc["transitions_per_period"] == len(orbit.transitions) == len(doc["transitions"])
    assert sum(doc["transition_counts"].values()) == len(orbit.transitions)
    assert doc["x0"] == dict(zip(orbit.state_names, orbit.x0.tolist(), strict=True))
    assert doc["outputs"]["delta2"] == orbit.outputs["delta2"].as_dict()
    assert np.allclose(orbit.event_phases * orbit.period + orbit.t0,
                       [tr.t for tr in orbit.transitions])
    assert orbit.segments and orbit.segments[0].t0 == orbit.t0
    assert orbit.segments[-1].t1 == pytest.approx(orbit.t0 + orbit.period, abs=1e-12)


def test_an_orbit_with_more_transitions_than_one_kernel_call_records() -> None:
    """Two forcing harmonics, w and 301 w, on a linear oscillator whose two identical
    modes switch at every zero of x: about 600 transitions per period, more than a
    kernel call's buffers hold, so Newton's maps pause and go on. The orbit is the
    linear closed form ``x = Re sum F_j e^{i w_j t} / (k - m w_j^2 + i c w_j)``."""
    orbit = pwsys.steady_state(pwsys.load(TWO_TONE))
    assert orbit.converged and orbit.method == "shooting", orbit.message

    def closed(t):
        return two_tone(t, 1.0)

    x0, v0 = closed(orbit.t0)
    np.testing.assert_allclose(orbit.x0, [x0, v0], rtol=0, atol=1e-10 * 0.05)
    t = orbit.t0 + np.linspace(0.0, 2 * np.pi, 2_000_001)
    x, _ = closed(t)
    crossings = int(np.count_nonzero(np.diff(np.sign(x)) != 0))
    assert crossings > 512
    assert orbit.transitions_per_period == crossings
    dt = t[1] - t[0]
    for sign, stat in ((1.0, orbit.outputs["x"].max), (-1.0, orbit.outputs["x"].min)):
        i = int(np.argmax(sign * x))  # the best sample, refined on the closed form
        best = minimize_scalar(lambda s, g=sign: -g * closed(s)[0],
                               bounds=(t[i] - dt, t[i] + dt), method="bounded",
                               options={"xatol": 1e-13})
        assert abs(stat - closed(best.x)[0]) <= 1e-12, (stat, closed(best.x)[0])


TWO_TONE = MODELS.parent / "tests" / "good_models" / "two_tone.yaml"


def two_tone(t: np.ndarray | float, F1: float) -> tuple:
    """The two-tone oscillator's steady state ``(x, v)``: the linear closed form
    ``x = Re sum F_j e^{i w_j t} / (k - m w_j^2 + i c w_j)``."""
    k, c, mass = 100.0, 1.0, 1.0
    amp = [(1.0, F1), (301.0, 3000.0)]
    z = sum(F * np.exp(1j * w * t) / (k - mass * w**2 + 1j * c * w) for w, F in amp)
    dz = sum(1j * w * F * np.exp(1j * w * t) / (k - mass * w**2 + 1j * c * w) for w, F in amp)
    return z.real, dz.real


def test_a_sweep_of_orbits_with_more_transitions_than_a_compiled_newton_holds() -> None:
    """A sweep continues point to point in compiled code while Newton's maps fit its
    buffers; these orbits (~600 transitions per period) do not, so every point goes on
    in Python, from the same predicted start. Each is the closed form."""
    values = [0.5, 1.0, 1.5, 2.0]
    res = pwsys.sweep(pwsys.load(TWO_TONE), "F1", values)
    for p, F1 in zip(res.points, values, strict=True):
        assert p.converged and p.method == "shooting", p.message
        # Newton's residual is at most tol = 1e-10 of 1 + |x|; the map contracts by
        # |mu| = exp(-c T / 2m) ~ 0.04, so the start is within ~1.05e-10 of the orbit.
        np.testing.assert_allclose(p.x0, two_tone(p.t0, F1), rtol=0, atol=1.1e-10)
        t = p.t0 + np.linspace(0.0, 2 * np.pi, 2_000_001)
        crossings = int(np.count_nonzero(np.diff(np.sign(two_tone(t, F1)[0])) != 0))
        assert p.transitions_per_period == crossings > 512
