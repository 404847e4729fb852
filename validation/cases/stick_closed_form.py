"""Case 2 -- eqs 8-10, 28, 29: pure stick against its closed form."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.optimize import brentq

import pwsys
from pwsys import BoundaryResult, CompiledModel

from ..common import (
    LINES,
    eq28_solution,
    eq29_gamma,
    figure,
    half_range,
    model,
    save,
    shade,
    stick_constants,
)
from ..registry import Check, at_most, equal, less_than, register

REL = 1e-9          # exact engine vs closed form: rounding level, with a wide margin
T_REL = 1e-9        # event time against the closed-form root (s)
STICK_FREQS = (0.5, 1.0, 1.5, 16.0, 20.0, 25.0, 30.0, 40.0)   # Hz, pure stick by linear theory
TRANSIENT_F, TRANSIENT_T = 0.5, 10.0   # Table 1 sticks at 0.5 Hz from the default state
ONSET_F = 1.0                          # ... and at 1 Hz the transient reaches |Gamma| = Tsf
STICK_SLIP_F, STICK_SLIP_T = 7.0, 1.0  # stick phases between slips (eq 28 with t_d > 0)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


@register("eq09_pure_stick", 2, "eqs 9, 28: pure stick equals the closed form")
def eq09_pure_stick(fig_path: Path) -> list[Check]:
    """Pure-stick motion of the driveline (eq 8) against the closed forms of eqs 9-10 and 28.

    Steady state: at eight frequencies where linear theory predicts pure stick, the
    periodic orbit (shooting) has no transition and its delta2 amplitude, mean, rms
    (exact orbit integrals) and phase equal eq (9). Transient: from the default state
    at 0.5 Hz the 10 s run equals eq (28) (homogeneous part from delta2(0) = Tm/K,
    delta2'(0) = 0) and eq (29) stays below Tsf; at 1 Hz the first stick -> slip event
    is the closed form's first root of Gamma = Tsf; at 7 Hz every stick phase between
    slips follows eq (28) from its own start t_d. These are exact solutions, so the
    threshold is rounding level: 1e-9 relative (times to 1e-9 s).

    Parameters
    ----------
    fig_path : Path
        Where the case writes its PNG figure.

    Returns
    -------
    list of Check
        One report row per check.
    """
    drive = model("driveline")
    checks: list[Check] = []

    # ---- steady states, eq (9)
    band = pwsys.boundaries(drive, "f", 0.3, 45.0, num=200)
    in_band = [f for f in STICK_FREQS if band.contains(f)]
    checks.append(equal("chosen frequencies inside the linear stick-slip band", len(in_band),
                        0))
    errs = {"amp": [], "mean": [], "rms": [], "phase": []}
    moving = 0
    for f in STICK_FREQS:
        hm = drive.numeric({"f": f})
        orbit = pwsys.steady_state(hm)
        c = stick_constants(hm.parameter_values())
        if not orbit.converged or orbit.transitions_per_period > 0:
            moving += 1
            continue
        d2 = orbit.outputs["delta2"]
        errs["amp"].append(abs(half_range(orbit, "delta2") - c["amp"]) / c["amp"])
        errs["mean"].append(abs(d2.mean - c["mean"]) / c["mean"])
        rms = np.sqrt(c["mean"] ** 2 + c["amp"] ** 2 / 2)
        errs["rms"].append(abs(d2.rms - rms) / rms)
        x0 = orbit.x0[hm.state_names.index("delta2")]
        ref = c["mean"] + c["amp"] * np.sin(c["w"] * orbit.t0 - c["psi"])
        errs["phase"].append(abs(x0 - ref) / c["amp"])
    checks.append(equal(f"orbits with a transition or not converged (of {len(STICK_FREQS)} "
                        "pure-stick frequencies)", moving, 0))
    for key, label in (("amp", "amplitude (max - min)/2"), ("mean", "mean"), ("rms", "rms"),
                       ("phase", "value at the orbit's phase t0 (per amplitude)")):
        checks.append(at_most(f"eq 9 steady state: delta2 {label}, max relative error",
                              max(errs[key], default=np.nan), REL))

    # ---- transient from rest in stick, eq (28) with t_d = 0
    hm = drive.numeric({"f": TRANSIENT_F})
    p = hm.parameter_values()
    run = pwsys.simulate(hm, TRANSIENT_T, dt_out=1e-3)
    d_cf, v_cf = eq28_solution(p, run.t, p["Tm"] / p["K"], 0.0)
    checks.append(equal(f"transient {TRANSIENT_F} Hz, {TRANSIENT_T:g} s: transitions",
                        len(run.transitions), 0))
    checks.append(less_than("transient: closed-form max |Gamma| (eq 29) / Tsf",
                            float(np.max(np.abs(eq29_gamma(p, run.t, d_cf, v_cf))) / p["Tsf"]),
                            1.0))
    checks.append(at_most("transient: delta2 vs eq 28, max error / max |delta2|",
                          _rel(run["delta2"], d_cf), REL))
    checks.append(at_most("transient: delta2_dot vs eq 28, max error / max |delta2_dot|",
                          _rel(run["delta2_dot"], v_cf), REL))
    transient = (run.t, run["delta2"], d_cf)

    # ---- onset of slip at 1 Hz: the closed form's first root of Gamma - Tsf
    hm1 = drive.numeric({"f": ONSET_F})
    p1 = hm1.parameter_values()

    def excess(t: float) -> float:
        d, v = eq28_solution(p1, np.array([t]), p1["Tm"] / p1["K"], 0.0)
        return float(eq29_gamma(p1, np.array([t]), d, v)[0] - p1["Tsf"])

    grid = np.linspace(0.0, 5.0, 50_001)
    d, v = eq28_solution(p1, grid, p1["Tm"] / p1["K"], 0.0)
    g = eq29_gamma(p1, grid, d, v) - p1["Tsf"]
    k = int(np.flatnonzero((g[:-1] < 0) & (g[1:] >= 0))[0])
    t_root = brentq(excess, grid[k], grid[k + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps)
    first = pwsys.simulate(hm1, 5.0, dt_out=1e-2).transitions[0]
    checks.append(Check(f"{ONSET_F} Hz: first transition is stick -> slip_pos", "= stick -> "
                        "slip_pos", f"{first.source} -> {first.target}",
                        (first.source, first.target) == ("stick", "slip_pos")))
    checks.append(at_most(f"{ONSET_F} Hz: |t(first slip) - closed-form root of Gamma = Tsf|",
                          abs(first.t - t_root), T_REL, "s"))

    # ---- stick phases between slips at 7 Hz: eq (28) from each phase's start t_d
    hm7 = drive.numeric({"f": STICK_SLIP_F})
    p7 = hm7.parameter_values()
    run7 = pwsys.simulate(hm7, STICK_SLIP_T, dt_out=2e-4)
    i2, i2d = hm7.state_names.index("delta2"), hm7.state_names.index("delta2_dot")
    trs = run7.transitions
    worst, phases, scale = 0.0, 0, float(np.max(np.abs(run7["delta2"])))
    pieces = []
    for a, b in zip(trs, [*trs[1:], None], strict=True):
        if a.target != "stick":
            continue
        t_end = b.t if b is not None else STICK_SLIP_T
        sel = (run7.t > a.t) & (run7.t < t_end)
        if sel.sum() < 2:
            continue
        d_ref, _ = eq28_solution(p7, run7.t[sel], a.state_after[i2], a.state_after[i2d],
                                 td=a.t)
        worst = max(worst, float(np.max(np.abs(run7["delta2"][sel] - d_ref))) / scale)
        phases += 1
        pieces.append((run7.t[sel], d_ref))
    checks.append(at_most(f"{STICK_SLIP_F} Hz: {phases} stick phases vs eq 28 from t_d, max "
                          "delta2 error / max |delta2|", worst if phases else np.nan, REL))

    _plot(fig_path, drive, band, transient, (run7, pieces))
    return checks


def _plot(fig_path: Path, drive: CompiledModel, band: BoundaryResult, transient: tuple,
          stick7: tuple) -> None:
    fig, axes = figure(2, 2, width=11.0, height=6.6)
    t, num, cf = transient
    ax = axes[0][0]
    ax.plot(t, num, **LINES[0], label="pwsys (exact engine)")
    ax.plot(t[::150], cf[::150], "o", mfc="none", mec="k", ms=4, label="eq 28 closed form")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("delta2 (rad)")
    ax.set_title(f"(a) transient in pure stick, f = {TRANSIENT_F} Hz, from delta2 = Tm/K")
    ax.legend()
    ax = axes[0][1]
    err = np.abs(num - cf)
    ax.semilogy(t, np.maximum(err, 1e-18), **LINES[0])
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|delta2 - eq 28| (rad)")
    ax.set_title("(b) difference from the closed form")
    # (c) eq (9) amplitude over frequency, nonlinear orbits on top
    ax = axes[1][0]
    fs = np.linspace(0.5, 40.0, 80)
    res = pwsys.sweep(drive, "f", fs)
    p = drive.defaults
    fine = np.linspace(0.3, 40.0, 600)
    amp = [stick_constants({**p, "f": f})["amp"] for f in fine]
    shade(ax, band.intervals, label="stick-slip (linear theory)")
    ax.plot(fine, amp, **LINES[0], label="eq 9 amplitude (pure stick)")
    half = (res.metric("delta2", "max") - res.metric("delta2", "min")) / 2
    ax.plot(fs, half, "o", mfc="none", mec="k", ms=3.5, label="nonlinear orbit (max-min)/2")
    ax.set_xlabel("f (Hz)")
    ax.set_ylabel("delta2 amplitude (rad)")
    ax.set_title("(c) steady state: eq 9 vs the nonlinear orbits")
    ax.legend()
    run7, pieces = stick7
    ax = axes[1][1]
    ax.plot(run7.t, run7["delta2"], **LINES[0], label="pwsys, 7 Hz (stick-slip)")
    for k, (tt, d_ref) in enumerate(pieces):
        ax.plot(tt[::40], d_ref[::40], "o", mfc="none", mec="0.4", ms=3,
                label="eq 28 from each stick start t_d" if k == 0 else None)
    ax.set_xlim(0.0, 0.5)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("delta2 (rad)")
    ax.set_title("(d) stick phases between slips: eq 28 with t_d > 0")
    ax.legend(loc="lower right")
    save(fig, fig_path, "Pure stick (eq 8): closed forms of eqs 9, 28 against the engine")
