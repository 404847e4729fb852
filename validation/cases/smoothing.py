"""Case 3 -- Figs 6-7, Sec. 5.6: the smoothed friction model against the discontinuous one."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import pwsys
from pwsys import NumericModel, Trajectory
from pwsys.core.smooth import integrate  # one solve_ivp run, with scipy's counts (nfev)

from ..common import LINES, figure, model, save
from ..registry import Check, at_least, at_most, greater_than, monotone, register, reported

F = 7.0                     # Hz, the excitation of Figs 6-7 (Table 1 values)
T_RUN = 1.0                 # s of the time histories, from the default (stuck) state
DT = 1e-3
SIGMAS = (0.5, 10.0, 100.0, 1000.0, 2000.0)
CLOSE = 0.01                # "almost identical" (Sec. 5.6): 1 % of the delta2 range
STUCK_SPEED = 1e-3          # rad/s: |delta1_dot| below this counts as stuck
NO_STICK = 0.01             # "no pure stick regime": stuck less than 1 % of the time
STIFF_WINDOW = 2e-3         # s: RK45 from the default state (clutch locked) over 2 ms
STIFF_SIGMAS = (100.0, 1000.0, 2000.0)


def _smooth(sigma: float, method: str = "LSODA") -> NumericModel:
    return model("driveline_smooth").numeric({"f": F, "sigma": sigma}).with_solver(
        method=method)


def _dev(run: Trajectory, ref: Trajectory, name: str = "delta2") -> float:
    return float(np.max(np.abs(run[name] - ref[name])) / np.max(np.abs(ref[name])))


@register("fig06_07_smoothing", 3, "Figs 6-7: smoothed (tanh) vs discontinuous friction")
def fig06_07_smoothing(fig_path: Path) -> list[Check]:
    """The smoothed friction Tf = Tsf tanh(sigma delta1_dot) (eqs 14-16) against the exact
    discontinuous model (eq 17) at 7 Hz, and the numerical stiffness of Sec. 5.6.

    Sec. 5.6 claims, checked with documented thresholds: sigma = 100 is "almost
    identical" to the discontinuous response (max delta2 difference over 1 s <= 1 % of
    max |delta2|; steady-state max/min/rms within 1 %); sigma = 0.5 shows no pure stick
    (|delta1_dot| < 1e-3 rad/s less than 1 % of the time) and a larger delta2
    difference. The smoothing converges to eq 17 as sigma grows (difference strictly
    decreasing over sigma = 0.5-2000, LSODA). Stiffness with RK45 (the paper's
    Dormand-Prince): right-hand-side evaluations per simulated second in stick grow at
    least half as fast as sigma (explicit stability limit ~ 1/sigma). Timings of one
    frequency (paper: 15 s smoothed vs 50 s discontinuous on a 1.7 GHz Pentium 4) are
    reported, with sanity checks only.

    Parameters
    ----------
    fig_path : Path
        Where the case writes its PNG figure.

    Returns
    -------
    list of Check
        One report row per check.
    """
    checks: list[Check] = []
    drive = model("driveline")
    exact_hm = drive.numeric({"f": F})
    t0 = time.perf_counter()
    exact = pwsys.simulate(exact_hm, T_RUN, dt_out=DT)
    wall_exact = time.perf_counter() - t0
    late = exact.t > 0.5
    stuck_exact = float(np.mean(exact["delta1_dot"][late] == 0.0))

    runs, walls = {}, {}
    for s in SIGMAS:
        t0 = time.perf_counter()
        runs[s] = pwsys.simulate(_smooth(s), T_RUN, dt_out=DT)
        walls[s] = time.perf_counter() - t0
    bad = [s for s, r in runs.items() if not r.completed]
    checks.append(Check("smoothed runs (LSODA, sigma = 0.5-2000, 1 s) completed",
                        "all completed", "all" if not bad else f"failed: {bad}", not bad))
    devs = {s: _dev(r, exact) for s, r in runs.items()}
    checks.append(at_most("sigma = 100: max |delta2 - discontinuous| / max |delta2| over 1 s",
                          devs[100.0], CLOSE))
    stuck = {s: float(np.mean(np.abs(r["delta1_dot"][late]) < STUCK_SPEED))
             for s, r in runs.items()}
    checks.append(at_most("sigma = 0.5: time fraction with |delta1_dot| < 1e-3 rad/s "
                          "(t > 0.5 s)", stuck[0.5], NO_STICK))
    checks.append(reported("discontinuous model: time fraction held at delta1_dot = 0 "
                           "(t > 0.5 s)", stuck_exact, stuck_exact > 0, "> 0"))
    checks.append(greater_than("sigma = 0.5 shows differences: its delta2 difference / "
                               "sigma = 100's", devs[0.5] / devs[100.0], 1.0))
    checks.append(monotone("delta2 difference from the discontinuous model vs sigma = "
                           "0.5, 10, 100, 1e3, 2e3 (LSODA)", [devs[s] for s in SIGMAS],
                           "decreasing", strict=True))
    checks.append(reported("sigma = 1e3 delta2 difference (Fig 7 calls it 'incorrect' with "
                           "the paper's RK45; here LSODA, error-controlled)", devs[1000.0],
                           np.isfinite(devs[1000.0]), "finite"))

    # Steady state at 7 Hz: smoothed sigma = 100 (LSODA shooting) vs the exact orbit.
    t0 = time.perf_counter()
    orbit_exact = pwsys.steady_state(exact_hm)
    wall_ss_exact = time.perf_counter() - t0
    t0 = time.perf_counter()
    orbit_s = pwsys.steady_state(_smooth(100.0))
    wall_ss_smooth = time.perf_counter() - t0
    conv = orbit_exact.converged and orbit_s.converged
    worst = max(abs(getattr(orbit_s.outputs["delta2"], k) - getattr(orbit_exact.outputs[
        "delta2"], k)) / abs(getattr(orbit_exact.outputs["delta2"], k))
        for k in ("max", "min", "rms")) if conv else np.nan
    checks.append(at_most("sigma = 100 steady state: delta2 max/min/rms, worst relative "
                          "difference from the discontinuous orbit", worst, CLOSE))

    # Stiffness: RK45 in stick, from the default (locked) state.
    hm0 = model("driveline_smooth")
    evals: dict[tuple[str, float], float] = {}
    steps: dict[float, float] = {}
    for method in ("RK45", "LSODA"):
        for s in STIFF_SIGMAS:
            hm = hm0.numeric({"f": F, "sigma": s}).with_solver(method=method)
            sol = integrate(hm, hm.structure.initial_mode, 0.0, STIFF_WINDOW, hm.x0[0])
            evals[(method, s)] = sol.nfev / STIFF_WINDOW
            if method == "RK45":
                steps[s] = STIFF_WINDOW / max(len(sol.t) - 1, 1)
    for s in STIFF_SIGMAS[1:]:
        ratio = evals[("RK45", s)] / evals[("RK45", 100.0)]
        checks.append(at_least(f"RK45 stiffness: RHS evaluations per simulated second, "
                               f"sigma = {s:g} / sigma = 100 (locked clutch, 2 ms)", ratio,
                               0.5 * s / 100.0))
    checks.append(reported("RK45 mean step in stick, sigma = 100 (README: about 1.7 us)",
                           steps[100.0] * 1e6, steps[100.0] > 0, "> 0"))
    lsoda_ratio = evals[("LSODA", 2000.0)] / evals[("LSODA", 100.0)]
    checks.append(reported("LSODA (stiff): RHS evaluations per simulated second, sigma = "
                           "2e3 / sigma = 100", lsoda_ratio, lsoda_ratio > 0, "> 0"))

    # Timing at one frequency: wall time per simulated second.
    T = 1.0 / F
    hm_rk = _smooth(100.0, "RK45")
    t0 = time.perf_counter()
    rk = pwsys.simulate(hm_rk, T, dt_out=DT)
    wall_rk = time.perf_counter() - t0
    ls = pwsys.simulate(_smooth(100.0), T, dt_out=DT)
    checks.append(at_most("RK45 vs LSODA, sigma = 100, one period: max |delta2 difference| / "
                          "max |delta2| (both rtol 1e-8)", _dev(rk, ls), 1e-5))
    for label, wall, span in (("discontinuous model (exact engine)", wall_exact, T_RUN),
                              ("smoothed sigma = 100, RK45", wall_rk, T),
                              ("smoothed sigma = 100, LSODA", walls[100.0], T_RUN)):
        checks.append(reported(f"timing, 7 Hz from rest: {label}, wall s per simulated s",
                               wall / span, wall > 0 and np.isfinite(wall), "> 0"))
    for label, wall, ok in (("discontinuous (shooting)", wall_ss_exact,
                             orbit_exact.converged),
                            ("smoothed sigma = 100, LSODA (FD shooting)", wall_ss_smooth,
                             orbit_s.converged)):
        checks.append(reported(f"timing, 7 Hz steady state: {label}, wall s", wall, ok,
                               "converged"))

    _plot(fig_path, exact, runs, devs, evals, steps)
    return checks


def _plot(fig_path: Path, exact: Trajectory, runs: dict, devs: dict, evals: dict,
          steps: dict) -> None:
    fig, axes = figure(3, 3, width=13.0, height=8.4)
    window = exact.t >= 0.5
    groups = (("Fig 6", (0.5, 100.0)), ("Fig 7", (1000.0, 2000.0)))
    for col, (tag, sig) in enumerate(groups):
        for row, (name, unit) in enumerate((("delta1_dot", "rad/s"), ("delta2", "rad"),
                                            ("Tf", "N m"))):
            ax = axes[row][col]
            ax.plot(exact.t[window], exact[name][window], **LINES[0],
                    label="discontinuous model")
            for k, s in enumerate(sig, 1):
                r = runs[s]
                ax.plot(r.t[window], r[name][window], **LINES[k], label=f"sigma = {s:g}")
            ax.set_ylabel(f"{name} ({unit})")
            if row == 0:
                ax.set_title(f"{tag}: time histories at {F:g} Hz")
                ax.legend(loc="upper right")
            if row == 2:
                ax.set_xlabel("t (s)")
    ax = axes[0][2]
    sig = np.array(STIFF_SIGMAS)
    ax.loglog(sig, [evals[("RK45", s)] for s in sig], "o-", color="k", mfc="none",
              label="RK45 (Dormand-Prince)")
    ax.loglog(sig, [evals[("LSODA", s)] for s in sig], "x--", color="k", label="LSODA")
    ax.loglog(sig, evals[("RK45", 100.0)] * sig / 100.0, ":", color="0.5",
              label="proportional to sigma")
    ax.set_xlabel("sigma (s/rad)")
    ax.set_ylabel("RHS evaluations per simulated s")
    ax.set_title("stiffness in stick (2 ms, clutch locked)")
    ax.legend()
    ax = axes[1][2]
    ax.loglog(list(devs), list(devs.values()), "o-", color="k", mfc="none")
    ax.axhline(CLOSE, color="0.5", ls="--", lw=0.8)
    ax.set_xlabel("sigma (s/rad)")
    ax.set_ylabel("max |delta2 - discontinuous| / max |delta2|")
    ax.set_title("convergence to eq 17 (LSODA, 1 s)")
    ax = axes[2][2]
    ax.loglog(sig, [steps[s] * 1e6 for s in sig], "o-", color="k", mfc="none")
    ax.set_xlabel("sigma (s/rad)")
    ax.set_ylabel("RK45 mean step in stick (us)")
    ax.set_title("RK45 step size")
    save(fig, fig_path, "Figs 6-7: smoothed friction (eq 14) vs the discontinuous model "
                        "(eq 17), and the stiffness of large sigma")
