"""The model library beyond the driveline: four models, each written in YAML only.

Every model (``models/bilinear.yaml``, ``ferri_heck.yaml``, ``hartung.yaml``,
``clearance.yaml``) loads, simulates to the end, and keeps the energy balance
``E(t1) - E(t0) = int (power_in - power_loss) dt`` to 1e-9 relative (the work
integrated by Gauss-Legendre on exact samples between events, where the power
is smooth). Then each is checked against references
computed here without pwsys:

* **bilinear** (Duan & Singh 2006, Fig. 8, eqs 32-35, 40, 41): in slip
  ``delta2`` is held at ``+-Tsf/K`` (constant to the last bit, within one ulp
  of the quotient) and ``delta2_dot == 0``; every stick -> slip jump keeps
  ``theta1' - theta3'`` (eq 40: ``delta1_dot`` after = ``delta2_dot`` before);
  every slip phase follows the closed form of eqs 36-41 (own implementation,
  with the exponent ``C/I1e`` of eq 38 -- eq 41 as printed, with ``C/I1``, is
  shown to be a misprint) to 1e-9 relative, and ends at the closed form's zero;
  the 7 Hz steady state stops twice per cycle with ``|delta2| <= Tsf/K`` and a
  flat top at ``+-Tsf/K`` (Fig. 11a/c).
* **ferri_heck** (eqs 49-50): a pure-stick orbit equals the closed-form
  harmonic response of the blade with the damper held (amplitude and phase at
  the shooting point, mean and rms, a sampled period to 1e-10, Floquet
  multipliers); the linear-theory stick-slip edges of ``boundaries``
  equal the roots of ``p |Y2(omega)| = 1``; the damper slips near resonance; the
  frequency response of the Fig. 17 case (f, p, r) = (2, 0.5, 0.2) peaks at
  0.9 <= omega <= 1.0, below both linear limits (damper stuck, damper free),
  with pure stick outside the linear-theory band and stick-slip inside it.
* **hartung** (eqs 51-52): at high friction every orbit is pure stick and
  equals the closed-form 1dof response with xi2 held; at low friction the
  absorber mass slips; the ``boundaries`` intervals are nested and shrink as
  ``rho_s`` grows, their edges equal the closed-form roots, and they vanish
  just above the closed-form peak of the contact force.
* **clearance** (gear pair with backlash, no paper): with the load fluctuation
  small against the mean load the orbit is the linear oscillator's closed form
  about ``x = b + F0/k``, and the contact-loss edges of ``boundaries`` are the
  closed-form roots of ``|X(omega)| = F0/k``; with impacts (double-sided at the
  defaults) the energy balance closes to 1e-9 and the spring force is zero in
  free flight.

Last, ``OutputStats.max/min`` of pure-stick orbits against the closed form
(this once caught a peak just inside a segment end that lost to the end
point by rounding).
"""

from __future__ import annotations

import numpy as np
import pytest
import reference
from helpers import load_model
from reference import gauss_times
from scipy.optimize import brentq, minimize_scalar

import pwsys

NAMES = ("bilinear", "ferri_heck", "hartung", "clearance")
MODELS = {name: load_model(name) for name in NAMES}
BIL, FH, HART, CLR = (MODELS[n] for n in NAMES)


def steady_state(model, **kwargs) -> pwsys.PeriodicOrbit:
    return pwsys.steady_state(model, **kwargs)


def exact_work(model, params: dict, t_end: float, run: pwsys.Trajectory) -> float:
    """Integral of power_in - power_loss over the run: Gauss-Legendre (16 nodes) on
    exact samples, on pieces of at most 0.1 rad of the fastest mode between events."""
    nm = model.numeric(params)
    rho = max(float(np.max(np.abs(np.linalg.eigvals(nm.M[0, m])))) for m in
              range(len(nm.mode_names)))
    cuts = np.r_[0.0, run.event_times, t_end]
    ts, ws = gauss_times(cuts, 0.1 / rho)
    fine = pwsys.simulate(nm, t_end, t_out=ts)
    assert fine.completed and np.array_equal(fine.event_times, run.event_times)
    return float(ws @ (fine["power_in"] - fine["power_loss"]))


# ---------------------------------------------------------------- all models
@pytest.mark.parametrize("name", NAMES)
def test_models_load_with_their_structure(name: str) -> None:
    model = MODELS[name]
    assert model.name == name and not model.smooth
    assert {"energy", "power_in", "power_loss"} <= set(model.output_names)
    assert model.summary().startswith(f"model {name} (")


@pytest.mark.parametrize(("name", "t_end"), [("bilinear", 1.0), ("ferri_heck", 60.0),
                                             ("hartung", 60.0), ("clearance", 60.0)])
def test_simulation_completes(name: str, t_end: float) -> None:
    run = pwsys.simulate(MODELS[name], t_end, dt_out=t_end / 1000)
    assert run.completed, run.message
    assert run.final_time == t_end and len(run.transitions) > 0
    assert np.all(np.isfinite(run.x)) and np.all(np.isfinite(run.y))


@pytest.mark.parametrize(("name", "t_end", "params"), [
    ("bilinear", 0.5, {}),                    # includes the eq-40 velocity jumps
    ("ferri_heck", 40.0, {}),
    ("hartung", 40.0, {"rho_s": 0.5}),
    ("clearance", 40.0, {}),                  # double-sided impacts
])
def test_energy_balance(name: str, t_end: float, params: dict) -> None:
    run = pwsys.simulate(MODELS[name], t_end, params=params, dt_out=t_end)
    assert run.completed and len(run.transitions) >= 4
    work = exact_work(MODELS[name], params, t_end, run)
    energy = run["energy"]
    change = energy[-1] - energy[0]
    scale = max(float(np.max(np.abs(energy))), abs(work))
    assert abs(change - work) <= 1e-9 * scale, (change, work)


# ------------------------------------------------------------------ bilinear
def _bil_run(t_end: float, dt: float, **params: float):
    hm = BIL.numeric(params)
    run = pwsys.simulate(hm, t_end, dt_out=dt)
    assert run.completed, run.message
    return hm, run


def test_bilinear_slip_holds_the_spring_at_saturation() -> None:
    hm, run = _bil_run(1.0, 1e-4)
    p = hm.parameter_values()
    sat = p["Tsf"] / p["K"]
    mode = np.array(run.mode_name_at_samples())
    for name, sign in (("slip_pos", 1.0), ("slip_neg", -1.0)):
        inside = mode == name
        assert inside.sum() > 100
        held = np.unique(run["delta2"][inside])
        assert held.size == 1  # not a bit of drift over the whole run
        assert abs(held[0] - sign * sat) <= np.spacing(sat)
        assert np.all(run["delta2_dot"][inside] == 0.0)
        assert np.all(run["Tf"][inside] == sign * p["Tsf"])
        assert np.all(sign * run["delta1_dot"][inside] >= 0)
    stick = mode == "stick"
    assert np.all(run["delta1_dot"][stick] == 0.0)
    assert np.all(np.abs(run["delta2"]) <= sat * (1 + 4 * np.finfo(float).eps))


def test_bilinear_stick_to_slip_jump_is_eq40() -> None:
    hm, run = _bil_run(1.0, 1e-3)
    i1, i2, i2d = (hm.state_names.index(s) for s in ("delta1_dot", "delta2", "delta2_dot"))
    p = hm.parameter_values()
    sat = p["Tsf"] / p["K"]
    jumps = [tr for tr in run.transitions if tr.source == "stick"]
    assert len(jumps) >= 10
    for tr in jumps:
        sign = 1.0 if tr.target == "slip_pos" else -1.0
        before, after = tr.state_before, tr.state_after
        assert before[i1] == 0.0 and sign * before[i2d] > 0
        assert after[i1] == before[i2d]            # delta1_dot(0+) = delta2_dot(0-)
        assert after[i2d] == 0.0                    # delta2_dot(0+) = 0
        # theta1' - theta3' = delta1_dot + delta2_dot is continuous (eq 40).
        assert after[i1] + after[i2d] == before[i1] + before[i2d]
        assert abs(before[i2] - sign * sat) <= 1e-12 * sat   # |Re| reached Tsf
    for tr in run.transitions:
        if tr.target == "stick":
            assert abs(tr.state_before[i1]) <= 1e-9 and tr.state_after[i1] == 0.0


def _eq41(t: np.ndarray, tc: float, V: float, sign: float, p: dict,
          exponent_inertia: float | None = None) -> np.ndarray:
    """delta1_dot in a slip phase from t = tc (eqs 36-41), by hand.

    I1e d1'' + C d1' = (Tm - sign Tsf) + Tpe sin(omega (tc + tau) ) with
    d1'(0) = V; eq (39) for a0, a1, a2 with phi_c = omega tc.
    """
    I1, I3, C = p["I1"], p["I3"], p["C"]
    I1e = I1 * I3 / (I1 + I3)
    Tpe = p["Tp"] * I3 / (I1 + I3)
    w = 2 * np.pi * p["f"]
    phi = w * tc
    den = I1e**2 * w**2 + C**2
    a0 = (p["Tm"] - sign * p["Tsf"]) / C
    a1 = Tpe * (C * np.sin(phi) - I1e * w * np.cos(phi)) / den
    a2 = Tpe * (C * np.cos(phi) + I1e * w * np.sin(phi)) / den
    tau = t - tc
    lam = C / (I1e if exponent_inertia is None else exponent_inertia)
    return (V - a0 - a1) * np.exp(-lam * tau) + a0 + a1 * np.cos(w * tau) + a2 * np.sin(w * tau)


def test_bilinear_slip_phases_follow_eq41() -> None:
    t_end = 0.6
    hm, run = _bil_run(t_end, 2e-5)
    p = hm.parameter_values()
    i2d = hm.state_names.index("delta2_dot")
    trs = run.transitions
    phases = [(trs[k], trs[k + 1]) for k in range(len(trs) - 1) if trs[k].source == "stick"]
    assert len(phases) >= 6 and {a.target for a, _ in phases} == {"slip_pos", "slip_neg"}
    worst = misprint = end_error = 0.0
    for start, stop in phases:
        assert stop.source == start.target and stop.target == "stick"
        sign = 1.0 if start.target == "slip_pos" else -1.0
        V = start.state_before[i2d]
        inside = (run.t > start.t) & (run.t < stop.t)
        assert inside.sum() > 50
        t = run.t[inside]
        ref = _eq41(t, start.t, V, sign, p)
        worst = max(worst, float(np.max(np.abs(run["delta1_dot"][inside] - ref)) / abs(V)))
        printed = _eq41(t, start.t, V, sign, p, exponent_inertia=p["I1"])
        misprint = max(misprint, float(np.max(np.abs(printed - ref)) / abs(V)))
        # The slip ends where the closed form reaches zero.
        root = brentq(lambda s, a=start, v=V, g=sign: _eq41(np.array(s), a.t, v, g, p),
                      t[-1], stop.t + 1e-6, xtol=1e-15, rtol=4 * np.finfo(float).eps)
        end_error = max(end_error, abs(root - stop.t))
    assert worst <= 1e-9, worst
    assert end_error <= 1e-11, end_error
    assert misprint > 1e-3  # eq (41) as printed (C/I1) does not solve eq (36)


def test_bilinear_7hz_steady_state_two_stops_per_cycle() -> None:
    """Fig. 11a/c: two stops per cycle, delta2 bounded by and reaching +-Tsf/K."""
    hm = BIL.numeric({"f": 7})
    orbit = steady_state(hm)
    assert orbit.converged and orbit.periods == 1, orbit.message
    assert orbit.entries_per_period("stick") == 2
    assert orbit.entries_per_period("slip_pos") == 1
    assert orbit.entries_per_period("slip_neg") == 1
    sat = hm.parameter_values()["Tsf"] / hm.parameter_values()["K"]
    d2 = orbit.outputs["delta2"]
    # The stick phases end at |Re| = Tsf located to ~1e-14 s (delta2 moves at ~20 rad/s):
    # the bound holds to that rounding (measured: 2e-15 and 8e-15 relative).
    tol = 1e-13 * sat
    assert d2.max <= sat + tol and d2.min >= -sat - tol
    assert d2.max == pytest.approx(sat, abs=tol) and d2.min == pytest.approx(-sat, abs=tol)
    assert orbit.mode_fraction["slip_pos"] > 0 and orbit.mode_fraction["slip_neg"] > 0
    assert orbit.stable


# ---------------------------------------------------------------- ferri_heck
def _fh_stick_closed_form(p: dict, w: float, y1: float) -> tuple[float, float, float]:
    """Blade response with the damper held at y1: mean, amplitude, phase lag.

    y2'' + 2 zeta y2' + (1 + p) y2 = f cos(w t) + p y1.
    """
    kk = 1 + p["p"]
    return (p["p"] * y1 / kk, p["f"] / np.hypot(kk - w**2, 2 * p["zeta"] * w),
            float(np.arctan2(2 * p["zeta"] * w, kk - w**2)))


def _one_period(hm, orbit, samples: int = 4001):
    """Exact samples of one period of the orbit (re-simulated from its point x0)."""
    T = orbit.forcing_period
    t = orbit.t0 + np.linspace(0.0, T, samples)
    run = pwsys.simulate(hm, t[-1], t0=orbit.t0, x0=orbit.x0, mode=orbit.mode0, t_out=t)
    assert run.completed
    return run


@pytest.mark.parametrize("w", [0.5, 1.7])
def test_ferri_heck_pure_stick_equals_closed_form(w: float) -> None:
    hm = FH.numeric({"omega": w})
    p = hm.parameter_values()
    orbit = steady_state(hm)
    assert orbit.converged and orbit.transitions_per_period == 0, orbit.message
    assert orbit.mode_fraction["stick"] == pytest.approx(1.0)
    names = hm.state_names
    y1 = orbit.x0[names.index("y1")]
    mean, amp, psi = _fh_stick_closed_form(p, w, y1)
    # The shooting point: amplitude and phase of y2 at t0 on the closed form.
    t0 = orbit.t0
    y2_0, v2_0 = orbit.x0[names.index("y2")], orbit.x0[names.index("y2_dot")]
    assert np.hypot(y2_0 - mean, v2_0 / w) == pytest.approx(amp, rel=1e-10)
    assert y2_0 == pytest.approx(mean + amp * np.cos(w * t0 - psi), abs=1e-10 * amp)
    assert v2_0 == pytest.approx(-amp * w * np.sin(w * t0 - psi), abs=1e-10 * amp * w)
    # Exact integrals over the orbit.
    y2 = orbit.outputs["y2"]
    assert y2.mean == pytest.approx(mean, abs=1e-10 * amp)
    assert y2.rms == pytest.approx(np.sqrt(mean**2 + amp**2 / 2), rel=1e-10)
    # One period, sampled: the closed form everywhere; the contact force inside |Gamma| < 1.
    run = _one_period(hm, orbit)
    ref = mean + amp * np.cos(w * run.t - psi)
    assert np.max(np.abs(run["y2"] - ref)) <= 1e-10 * amp
    assert np.all(run["y1_dot"] == 0.0)
    assert np.max(np.abs(run["y1"] - y1)) <= 1e-14 * max(1.0, abs(y1))
    gamma_bound = p["p"] * (abs(mean - y1) + amp)
    assert gamma_bound < 1 and np.max(np.abs(run["Gamma"])) <= gamma_bound * (1 + 1e-10)
    # Floquet multipliers exp(lambda T) of the held blade.
    lam = np.roots([1, 2 * p["zeta"], 1 + p["p"]])
    expected = np.sort(np.abs(np.exp(lam * 2 * np.pi / w)))
    assert orbit.active_states == ("y2", "y2_dot")
    assert np.allclose(np.sort(np.abs(orbit.floquet_multipliers)), expected, rtol=1e-9)


def _fh_edges(p: dict) -> np.ndarray:
    """omega where p |Y2| = 1 with the damper held at 0: roots in s = omega^2 of
    s^2 + (4 zeta^2 - 2 (1 + p)) s + (1 + p)^2 - (p f)^2 = 0."""
    kk = 1 + p["p"]
    s = np.roots([1, 4 * p["zeta"] ** 2 - 2 * kk, kk**2 - (p["p"] * p["f"]) ** 2])
    return np.sort(np.sqrt(s.real))


def test_ferri_heck_boundaries_equal_closed_form() -> None:
    res = pwsys.boundaries(FH, "omega", 0.3, 2.5, mode="stick")
    lo, hi = _fh_edges(FH.defaults)
    assert len(res.intervals) == 1
    assert res.intervals[0] == pytest.approx([lo, hi], abs=1e-9)


def test_ferri_heck_slips_at_resonance() -> None:
    hm = FH.numeric({"omega": 0.94})
    orbit = steady_state(hm)
    assert orbit.converged and orbit.periods == 1, orbit.message
    assert orbit.entries_per_period("slip_pos") >= 1 and orbit.entries_per_period("slip_neg") >= 1
    assert orbit.mode_fraction["stick"] < 0.5
    g = orbit.outputs["g"]
    assert g.max <= 1 + 1e-12 and g.min >= -1 - 1e-12
    pp = hm.parameter_values()["p"]
    for tr in orbit.transitions:
        if tr.source == "stick":  # leaves stick where the contact force reaches +-1
            y1, _, y2, _ = tr.state_before
            assert abs(abs(pp * (y2 - y1)) - 1) <= 1e-9  # Gamma = p (y2 - y1), eq (49)


def _fh_linear_amplitude(p: dict, w: float, free: bool) -> float:
    """|Y2| of the linear 2dof system: damper free (frictionless) or stuck."""
    if not free:
        return _fh_stick_closed_form(p, w, 0.0)[1]
    A = np.array([[1 + p["p"] - w**2 + 2j * p["zeta"] * w, -p["p"]],
                  [-p["p"], p["p"] - p["r"] * w**2]])
    return float(abs(np.linalg.solve(A, [p["f"], 0.0])[0]))


def test_ferri_heck_frequency_response_as_fig17() -> None:
    p = FH.defaults
    assert (p["f"], p["p"], p["r"]) == (2.0, 0.5, 0.2)
    ws = np.round(np.arange(0.60, 1.80, 0.02), 10)
    amp, slips, prev = [], [], None
    for w in ws:
        orbit = steady_state(FH.numeric({"omega": w}), guess=prev)
        assert orbit.converged, (w, orbit.message)
        prev = orbit
        y2 = orbit.outputs["y2"]
        amp.append((y2.max - y2.min) / 2)
        two_way = (orbit.entries_per_period("slip_pos") >= 1
                   and orbit.entries_per_period("slip_neg") >= 1)
        slips.append((two_way, max(orbit.outputs["Gamma"].max, -orbit.outputs["Gamma"].min)))
    amp = np.array(amp)
    w_peak = ws[np.argmax(amp)]
    assert 0.9 <= w_peak <= 1.0, w_peak
    # Both linear limits resonate far higher: the damper works.
    w_free = np.sqrt(2 - np.sqrt(1.5))  # frictionless 2dof resonance (r = 0.2, p = 0.5)
    assert amp.max() < 0.5 * _fh_linear_amplitude(p, w_free, free=True)
    assert amp.max() < 0.5 * _fh_linear_amplitude(p, np.sqrt(1 + p["p"]), free=False)
    # Outside the linear-theory band (by 0.03) the damper stays on the friction limit:
    # no two-way slip, |Gamma| <= 1 up to a creep (below); inside it slips both ways.
    # (The damper position is arbitrary in stick, so orbits reached from a transient
    # may graze |Gamma| = 1 and creep one way by a tiny slip per period: measured
    # max |Gamma| - 1 ~ 2e-6 at omega = 0.62-0.70, converged to the shooting tolerance.)
    lo, hi = _fh_edges(p)
    for w, (two_way, gmax) in zip(ws, slips, strict=True):
        if w < lo - 0.03 or w > hi + 0.03:
            assert not two_way and gmax <= 1 + 1e-4, (w, gmax)
        elif lo + 0.03 < w < hi - 0.03:
            assert two_way, w


# ------------------------------------------------------------------- hartung
def _hart_closed_form(p: dict, w: float, xi2: float) -> tuple[float, float, float]:
    """Body 1 with body 2 held at xi2: mean, amplitude, phase lag.

    m xi1'' + c xi1' + (1 + k) xi1 = k cos(w t) + xi2.
    """
    kk = 1 + p["k"]
    return (xi2 / kk, p["k"] / np.hypot(kk - p["m"] * w**2, p["c"] * w),
            float(np.arctan2(p["c"] * w, kk - p["m"] * w**2)))


def _hart_gamma_peak(p: dict) -> float:
    """Largest contact-force amplitude over omega, body 2 held at 0 (closed form)."""
    def neg(w: float) -> float:
        return -_hart_closed_form(p, w, 0.0)[1] * np.hypot(1.0, p["c"] * w)
    grid = np.linspace(0.1, 5.0, 100001)
    i = int(np.argmin([neg(w) for w in grid]))
    res = minimize_scalar(neg, bounds=(grid[i - 1], grid[i + 1]), method="bounded",
                          options={"xatol": 1e-12})
    return -float(res.fun)


@pytest.mark.parametrize("w", [0.5, 1.0, 1.4, 2.0])
def test_hartung_pure_stick_at_high_friction_is_linear(w: float) -> None:
    hm = HART.numeric({"omega": w, "rho_s": 10.0})
    p = hm.parameter_values()
    orbit = steady_state(hm)
    assert orbit.converged and orbit.transitions_per_period == 0, orbit.message
    assert orbit.mode_fraction["stick"] == pytest.approx(1.0)
    names = hm.state_names
    xi2 = orbit.x0[names.index("xi2")]
    assert orbit.x0[names.index("xi2_dot")] == 0.0
    mean, amp, psi = _hart_closed_form(p, w, xi2)
    x0, v0 = orbit.x0[names.index("xi1")], orbit.x0[names.index("xi1_dot")]
    assert np.hypot(x0 - mean, v0 / w) == pytest.approx(amp, rel=1e-10)
    assert x0 == pytest.approx(mean + amp * np.cos(-psi), abs=1e-10 * amp)
    assert v0 == pytest.approx(-amp * w * np.sin(-psi), abs=1e-10 * amp * w)
    x1 = orbit.outputs["xi1"]
    assert x1.mean == pytest.approx(mean, abs=1e-10 * amp)
    assert x1.rms == pytest.approx(np.sqrt(mean**2 + amp**2 / 2), rel=1e-10)
    run = _one_period(hm, orbit)
    assert np.max(np.abs(run["xi1"] - (mean + amp * np.cos(w * run.t - psi)))) <= 1e-10 * amp
    # Held by a zero flow: exactly still in speed, still to rounding in position (the
    # matrix exponential of the whole mode leaves ~5e-16 in the zero rows; measured).
    assert np.all(run["xi2_dot"] == 0.0)
    assert np.max(np.abs(run["xi2"] - xi2)) <= 1e-14 * max(1.0, abs(xi2))
    # Contact force c xi1' + xi1 - xi2: amplitude amp sqrt(1 + (c w)^2) about mean - xi2.
    gamp = amp * np.hypot(1.0, p["c"] * w)
    gamma_bound = abs(mean - xi2) + gamp
    assert gamma_bound < p["rho_s"]
    assert np.max(np.abs(run["Gamma"])) <= gamma_bound * (1 + 1e-10)
    assert np.max(np.abs(run["Gamma"])) >= gamma_bound * (1 - 1e-6)  # reached (sampled)
    lam = np.roots([p["m"], p["c"], 1 + p["k"]])
    expected = np.sort(np.abs(np.exp(lam * 2 * np.pi / w)))
    assert orbit.active_states == ("xi1", "xi1_dot")
    assert np.allclose(np.sort(np.abs(orbit.floquet_multipliers)), expected, rtol=1e-9)


@pytest.mark.parametrize("rho_s", [0.5, 2.0])
def test_hartung_stick_slip_at_low_friction(rho_s: float) -> None:
    hm = HART.numeric({"omega": 1.4, "rho_s": rho_s})
    orbit = steady_state(hm)
    assert orbit.converged and orbit.periods == 1, orbit.message
    assert orbit.entries_per_period("slip_pos") >= 1 and orbit.entries_per_period("slip_neg") >= 1
    assert orbit.mode_fraction["stick"] < 1
    f = orbit.outputs["Ff"]
    assert f.max <= rho_s * (1 + 1e-12) and f.min >= -rho_s * (1 + 1e-12)
    # The friction limits the response far below the stuck system's linear resonance.
    lin = _hart_closed_form(hm.parameter_values(), 1.4, 0.0)[1]
    x1 = orbit.outputs["xi1"]
    assert (x1.max - x1.min) / 2 < 0.5 * lin


def _hart_edges(p: dict, rho: float) -> np.ndarray:
    """omega where |Gamma| = rho with body 2 held at 0: in s = omega^2,
    k^2 (1 + c^2 s) = rho^2 ((1 + k - m s)^2 + c^2 s)."""
    m, c, k = p["m"], p["c"], p["k"]
    kk = 1 + k
    s = np.roots([rho**2 * m**2, rho**2 * (c**2 - 2 * kk * m) - k**2 * c**2,
                  rho**2 * kk**2 - k**2])
    s = s.real[(np.abs(s.imag) < 1e-12) & (s.real > 0)]
    return np.sort(np.sqrt(s))


def test_hartung_boundaries_shrink_as_friction_grows() -> None:
    p = HART.defaults
    lo_w, hi_w = 0.2, 3.0
    peak = _hart_gamma_peak(p)
    prev = None
    # (The scan of boundaries() has a step (hi - lo)/(num - 1): a band narrower than
    # that is missed -- at 0.999 of the peak the band is 0.0045 wide.)
    for rho in (1.0, 2.0, 4.0, 7.0, 0.98 * peak):
        res = pwsys.boundaries(HART, "omega", lo_w, hi_w, mode="stick",
                               params={"rho_s": rho}, num=400)
        assert len(res.intervals) == 1, (rho, res.intervals)
        a, b = res.intervals[0]
        assert [a, b] == pytest.approx(list(_hart_edges(p, rho)), abs=1e-9)
        if prev is not None:
            assert prev[0] < a < b < prev[1]  # nested, strictly narrower
        prev = (a, b)
        assert res.contains(np.sqrt((1 + p["k"]) / p["m"]))  # around the stuck resonance
    res = pwsys.boundaries(HART, "omega", lo_w, hi_w, mode="stick",
                           params={"rho_s": 1.001 * peak}, num=400)
    assert res.intervals == [] and res.locked_intervals == [[lo_w, hi_w]]
    # Below it the nonlinear orbits agree: rho_s = 2 slips inside the band, sticks outside.
    band = _hart_edges(p, 2.0)
    for w, slips in ((band[0] - 0.04, False), (1.4, True), (band[1] + 0.04, False)):
        orbit = steady_state(HART.numeric({"omega": w, "rho_s": 2.0}))
        assert orbit.converged and (orbit.mode_fraction["stick"] < 1) == slips, w


# ----------------------------------------------------------------- clearance
def _clr_closed_form(p: dict, w: float) -> tuple[float, float, float]:
    """Drive-flank contact only: mean b + F0/k, amplitude, phase lag."""
    return (p["b"] + p["F0"] / p["k"],
            p["F1"] / np.hypot(p["k"] - p["m"] * w**2, p["c"] * w),
            float(np.arctan2(p["c"] * w, p["k"] - p["m"] * w**2)))


@pytest.mark.parametrize(("F0", "F1", "w"), [(0.1, 0.05, 1.5), (0.1, 0.05, 0.5),
                                             (1.5, 0.2, 0.9), (2.0, 0.05, 1.0)])
def test_clearance_without_impacts_is_the_linear_oscillator(F0: float, F1: float,
                                                            w: float) -> None:
    hm = CLR.numeric({"F0": F0, "F1": F1, "omega": w})
    p = hm.parameter_values()
    mean, amp, psi = _clr_closed_form(p, w)
    assert amp < F0 / p["k"]  # the case keeps contact by construction
    orbit = steady_state(hm)
    assert orbit.converged and orbit.transitions_per_period == 0, orbit.message
    assert orbit.mode_fraction["contact_pos"] == pytest.approx(1.0)
    x = orbit.outputs["x"]
    assert x.max == pytest.approx(mean + amp, rel=1e-10)
    assert x.min == pytest.approx(mean - amp, rel=1e-10)
    assert x.mean == pytest.approx(mean, rel=1e-10)
    assert x.rms == pytest.approx(np.sqrt(mean**2 + amp**2 / 2), rel=1e-10)
    assert orbit.x0[0] == pytest.approx(mean + amp * np.cos(-psi), abs=1e-10 * amp)
    assert orbit.x0[1] == pytest.approx(-amp * w * np.sin(-psi), abs=1e-10 * amp * w)
    fk = orbit.outputs["Fk"]
    assert fk.mean == pytest.approx(F0, rel=1e-10)
    lam = np.roots([p["m"], p["c"], p["k"]])
    expected = np.sort(np.abs(np.exp(lam * 2 * np.pi / w)))
    assert np.allclose(np.sort(np.abs(orbit.floquet_multipliers)), expected, rtol=1e-9)


def test_clearance_contact_loss_edges_equal_closed_form() -> None:
    """Contact is lost where |X(omega)| = F0/k: in s = omega^2,
    m^2 s^2 + (c^2 - 2 k m) s + k^2 - (k F1/F0)^2 = 0."""
    fixed = {"F1": 0.05}
    res = pwsys.boundaries(CLR, "omega", 0.3, 2.0, mode="contact_pos", params=fixed)
    p = CLR.parameters(fixed)
    m, c, k = p["m"], p["c"], p["k"]
    s = np.roots([m**2, c**2 - 2 * k * m, k**2 - (k * p["F1"] / p["F0"]) ** 2])
    assert len(res.intervals) == 1
    assert res.intervals[0] == pytest.approx(list(np.sort(np.sqrt(s.real))), abs=1e-9)
    # And the nonlinear orbits: impacts inside the band, none outside.
    for w, impacts in ((0.65, False), (1.0, True), (1.3, False)):
        orbit = steady_state(CLR.numeric({**fixed, "omega": w}))
        assert orbit.converged and (orbit.transitions_per_period > 0) == impacts, w


def test_clearance_impacts_obey_the_dead_zone() -> None:
    hm = CLR.numeric()
    p = hm.parameter_values()
    orbit = steady_state(hm)
    assert orbit.converged and orbit.periods == 1 and orbit.stable, orbit.message
    kinds = {(tr.source, tr.target) for tr in orbit.transitions}
    assert kinds == {("contact_pos", "free"), ("free", "contact_neg"),
                     ("contact_neg", "free"), ("free", "contact_pos")}
    run = pwsys.simulate(hm, 3 * orbit.forcing_period, x0=orbit.x0, mode=orbit.mode0,
                         dt_out=1e-3)
    assert run.completed
    mode = np.array(run.mode_name_at_samples())
    x, fk = run["x"], run["Fk"]
    b, k = p["b"], p["k"]
    tol = 1e-12 * b
    assert np.all(fk[mode == "free"] == 0.0) and np.all(np.abs(x[mode == "free"]) <= b + tol)
    assert np.all(x[mode == "contact_pos"] >= b - tol)
    assert np.all(x[mode == "contact_neg"] <= -b + tol)
    assert np.allclose(fk[mode == "contact_pos"], k * (x[mode == "contact_pos"] - b),
                       rtol=0, atol=1e-14)
    for tr in run.transitions:  # contact changes at x = +-b, state continuous
        assert abs(abs(tr.state_before[0]) - b) <= 1e-12 * b
        assert np.array_equal(tr.state_before, tr.state_after)


# ------------------------------------------- a framework limitation, recorded
@pytest.mark.parametrize(("name", "params"), [
    ("ferri_heck", {"omega": 1.7}),
    ("hartung", {"omega": 1.4, "rho_s": 10.0}),
    ("ferri_heck", {"omega": 0.5}),
    ("hartung", {"omega": 0.5, "rho_s": 10.0}),
])
def test_orbit_extrema_of_pure_stick_orbits(name: str, params: dict) -> None:
    """OutputStats.max/min of a pure-stick orbit against the closed form."""
    hm = MODELS[name].numeric(params)
    orbit = steady_state(hm)
    assert orbit.converged and orbit.transitions_per_period == 0
    w = params["omega"]
    if name == "ferri_heck":
        sig = "y2"
        mean, amp, _ = _fh_stick_closed_form(hm.parameter_values(), w, orbit.x0[0])
    else:
        sig = "xi1"
        mean, amp, _ = _hart_closed_form(hm.parameter_values(), w, orbit.x0[2])
    stats = orbit.outputs[sig]
    assert stats.max == pytest.approx(mean + amp, rel=1e-10, abs=1e-12 * amp)
    assert stats.min == pytest.approx(mean - amp, rel=1e-10, abs=1e-12 * amp)


# ------------------------------------- every model's orbits against its reference
REFERENCES = {"bilinear": reference.bilinear, "clearance": reference.clearance,
              "ferri_heck": reference.ferri_heck, "hartung": reference.hartung}


@pytest.mark.parametrize(("name", "params"), [
    ("bilinear", {}), ("bilinear", {"f": 12.0}), ("bilinear", {"f": 3.0, "Tsf": 250.0}),
    ("clearance", {}), ("clearance", {"omega": 0.4}), ("clearance", {"omega": 0.709}),
    ("ferri_heck", {}), ("ferri_heck", {"omega": 0.9}), ("ferri_heck", {"omega": 1.2}),
    ("hartung", {}), ("hartung", {"omega": 1.1}), ("hartung", {"omega": 0.8, "rho_s": 0.5}),
])
def test_orbits_match_the_hand_written_reference(name: str, params: dict) -> None:
    """The steady state is periodic under the independent integrator, with the orbit's
    transitions at its times, and the max/min/mean/rms of every state are the
    reference's (extrema at solve_ivp's zeros of the state's rate, or piece ends)."""
    orbit = steady_state(MODELS[name], params=params)
    assert orbit.converged, orbit.message
    system = REFERENCES[name](orbit.parameters)
    n = len(orbit.state_names)
    zeros = {f"d{i}": (lambda m, t, x, i=i: system.modes[m].rhs(t, x)[i]) for i in range(n)}
    want = system.run(orbit.t0, orbit.t0 + orbit.period, orbit.x0, orbit.mode0, zeros=zeros)
    assert want.min_guard_margin() > 1e-5  # no grazing: the structure is not in doubt
    assert [(e.source, e.target) for e in want.events] == \
        [(tr.source, tr.target) for tr in orbit.transitions]
    if want.events:
        assert np.max(np.abs(want.times - [tr.t for tr in orbit.transitions])) <= 1e-9
    assert want.final_mode == orbit.mode0
    scale = 1.0 + np.abs(orbit.x0)
    active = [orbit.state_names.index(s) for s in orbit.active_states]
    assert np.all(np.abs(want.final_state - orbit.x0)[active] <= 1e-9 * scale[active])
    moments = want.mean_rms({s: (lambda m, t, x, i=i: x[i])
                             for i, s in enumerate(orbit.state_names)}, 2.5 * system.h_max)
    for i, state in enumerate(orbit.state_names):
        if name == "bilinear" and state == "delta1":
            continue  # cyclic: drifts over the orbit, its level is arbitrary
        mx, mn = want.extremes(lambda m, t, x, i=i: x[i], f"d{i}")
        mean, rms = moments[state]
        got = orbit.outputs[state]
        size = 1.0 + max(abs(mx), abs(mn))
        for stat, value in (("max", mx), ("min", mn), ("mean", mean), ("rms", rms)):
            assert abs(getattr(got, stat) - value) <= 1e-9 * size, (state, stat)


@pytest.mark.parametrize(("omega", "starts", "periods", "other"),
                         [(0.709, 32, 1, False), (0.935, 32, 4, False), (0.313, 32, None, False),
                          (0.991, 0, None, False), (0.991, 32, 4, True)])
def test_clearance_orbits_found_from_rest_are_attractors(omega: float, starts: int, periods,
                                                         other: bool) -> None:
    """The backlash oscillator has coexisting orbits. What the search reports is stable
    and attracts: from its point, perturbed by 1e-3, 200 forcing periods later the run is
    back on it (to rounding). Where the motion from rest reaches no orbit of period <= 8
    within 400 periods, it says so (and names the unstable orbit Newton found there
    instead), unless Newton from other starts finds a stable one (0.991: period 4)."""
    # (tol 1e-13: the orbit's point to rounding, as the check below asks of it)
    orbit = steady_state(CLR, params={"omega": omega}, tol=1e-13, starts=starts)
    assert orbit.periods == periods and orbit.other_start == other
    if periods is None:
        assert not orbit.converged and orbit.message.startswith("no ")
        assert "periodic orbit" in orbit.message
        return
    assert orbit.converged and orbit.stable
    assert np.all(np.abs(orbit.floquet_multipliers) < 1)
    T = orbit.forcing_period
    x = orbit.x0 + np.array([1e-3, -1e-3])
    run = pwsys.simulate(CLR, orbit.t0 + 200 * T, params={"omega": omega}, t0=orbit.t0, x0=x,
                         mode=orbit.mode0, t_out=[orbit.t0 + 200 * T])
    assert run.mode_names[run.final_mode] == orbit.mode0
    assert np.max(np.abs(run.final_state - orbit.x0)) <= 1e-10
