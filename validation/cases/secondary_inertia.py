"""Cases 5-6 -- Figs 11-13, Sec. 6.2: the effect of the secondary inertia I2."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import pwsys
from pwsys import NumericModel

from ..common import LINES, MARKERS, figure, model, one_period, save, width_of
from ..registry import (
    Check,
    at_least,
    at_most,
    equal,
    fmt_seq,
    greater_than,
    monotone,
    register,
    reported,
)

F = 7.0                               # Hz: Figs 11 and 12 (Table 1 values)
RATIOS = (0.0, 0.01, 0.1, 0.2, 0.4)   # I2/I1 of Fig 13 (0: the bilinear model of Fig 8)
FIG12 = (0.0, 0.1, 0.2, 0.4)          # I2/I1 of Fig 12
FREQS = np.linspace(1.0, 40.0, 79)    # Hz, 0.5 Hz steps
# |delta2| = Tsf/K holds to event-location rounding: events are located to ~1e-14 s
# (README) while delta2 moves at up to ~1e2 rad/s, ~1e-12 rad or ~3e-12 of Tsf/K.
BOUND = 1e-11


def _hm(ratio: float, f: float = F) -> NumericModel:
    if ratio == 0.0:
        return model("bilinear").numeric({"f": f})
    return model("driveline").numeric({"f": f, "I2": f"{ratio}*I1"})


def _label(ratio: float) -> str:
    return "I2/I1 = 0 (bilinear)" if ratio == 0.0 else f"I2/I1 = {ratio:g}"


@register("fig11_phase_planes", 5, "Fig 11: phase planes, bilinear vs I2/I1 = 0.01")
def fig11_phase_planes(fig_path: Path) -> list[Check]:
    """Phase planes of the 7 Hz steady state (Fig 11): the bilinear model (I2 = 0,
    models/bilinear.yaml) against the driveline with I2/I1 = 0.01.

    Paper's claims: with I2 = 0 the friction interface stops twice per cycle and delta2
    is bounded by +-Tsf/K (it is held there in slip, so the bound is reached: a
    tolerance-free invariant, checked to event-location rounding, 1e-12 relative); with
    I2/I1 = 0.01 there are more than 2 stops per cycle and delta2 oscillates about
    +-Tsf/K, i.e. it overshoots the bilinear bound on both sides.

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
    runs = {}
    for ratio in (0.0, 0.01):
        hm = _hm(ratio)
        p = hm.parameter_values()
        sat = p["Tsf"] / p["K"]
        orbit = pwsys.steady_state(hm)
        if not orbit.converged:
            checks.append(Check(f"{_label(ratio)}: 7 Hz steady state converged", "converged",
                                orbit.message, False))
            continue
        d2 = orbit.outputs["delta2"]
        stops = orbit.entries_per_period("stick")
        if ratio == 0.0:
            checks.append(equal("I2/I1 = 0: stops (entries into stick) per cycle", stops, 2))
            checks.append(at_most("I2/I1 = 0: |max delta2 / (Tsf/K) - 1| (bounded by, and "
                                  "reaching, Tsf/K)", abs(d2.max / sat - 1), BOUND))
            checks.append(at_most("I2/I1 = 0: |-min delta2 / (Tsf/K) - 1| (bounded by, and "
                                  "reaching, -Tsf/K)", abs(-d2.min / sat - 1), BOUND))
        else:
            checks.append(greater_than("I2/I1 = 0.01: stops per cycle", stops, 2))
            checks.append(greater_than("I2/I1 = 0.01: max delta2 / (Tsf/K) (overshoot)",
                                       d2.max / sat, 1.0))
            checks.append(greater_than("I2/I1 = 0.01: -min delta2 / (Tsf/K) (overshoot)",
                                       -d2.min / sat, 1.0))
        runs[ratio] = (one_period(hm, orbit, dt=2e-5), sat)
    _plot_phase(fig_path, runs)
    return checks


def _plot_phase(fig_path: Path, runs: dict) -> None:
    fig, axes = figure(2, 2, width=10.0, height=7.0)
    for col, (ratio, (run, sat)) in enumerate(sorted(runs.items())):
        ax = axes[0][col]
        ax.plot(run["delta1"] - run["delta1"][0], run["delta1_dot"], **LINES[0])
        ax.set_xlabel("delta1 - delta1(t0) (rad)")
        ax.set_ylabel("delta1_dot (rad/s)")
        ax.set_title(f"({'ab'[col]}) {_label(ratio)}: friction interface")
        ax = axes[1][col]
        ax.plot(run["delta2"], run["delta2_dot"], **LINES[0])
        for s in (sat, -sat):
            ax.axvline(s, color="0.5", ls="--", lw=0.8)
        ax.set_xlabel("delta2 (rad)  (dashed: +-Tsf/K)")
        ax.set_ylabel("delta2_dot (rad/s)")
        ax.set_title(f"({'cd'[col]}) {_label(ratio)}: spring")
    save(fig, fig_path, f"Fig 11: phase planes of the {F:g} Hz steady state")


@register("fig12_13_secondary_inertia", 6,
          "Figs 12-13: effect of I2 on time histories and frequency responses")
def fig12_13_secondary_inertia(fig_path: Path) -> list[Check]:
    """The effect of I2 (Sec. 6.2): 7 Hz time histories (Fig 12) and steady-state
    frequency responses of delta2 over 1-40 Hz (Fig 13) for I2/I1 = 0 (bilinear), 0.01,
    0.1, 0.2, 0.4, with the linear-theory stick-slip boundaries.

    Paper's claims, checked qualitatively (the paper gives no numbers): at 7 Hz the
    negative slip disappears when I2 = 0.4 I1 (and exists below); an increase in I2
    decreases the severity of the stick-slip at 7 Hz (read as: time in slip per cycle
    and peak slip speed do not increase); increasing I2 narrows the stick-slip regime
    (linear theory, strictly; the nonlinear sweep on its 0.5 Hz grid, non-increasing);
    the max-to-min of delta2 over the pure-stick regime is lowered as I2 grows (at every
    sweep frequency that is pure stick for all five), while the values over the
    stick-slip regime go up (peak of max delta2 strictly increasing); the bilinear peak
    is flat at Tsf/K. Tolerance-free: every sweep orbit converges and slips exactly
    where linear theory says so.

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
    # ---- Fig 12: 7 Hz steady states
    neg, slip_time, peak_speed, stops, hist = {}, {}, {}, {}, {}
    for ratio in FIG12:
        hm = _hm(ratio)
        orbit = pwsys.steady_state(hm)
        neg[ratio] = (orbit.entries_per_period("slip_neg"), orbit.mode_fraction["slip_neg"])
        slip_time[ratio] = 1.0 - orbit.mode_fraction["stick"]
        s = orbit.outputs["delta1_dot"]
        peak_speed[ratio] = max(s.max, -s.min)
        stops[ratio] = orbit.entries_per_period("stick")
        hist[ratio] = one_period(hm, orbit, periods=2, dt=5e-5)
    checks.append(Check("7 Hz, I2 = 0.4 I1: negative slips per cycle, time fraction in "
                        "negative slip", "= 0, = 0", f"{neg[0.4][0]:g}, {neg[0.4][1]:g}",
                        neg[0.4] == (0.0, 0.0)))
    checks.append(at_least("7 Hz, I2/I1 = 0, 0.1, 0.2: fewest negative slips per cycle",
                           min(neg[r][0] for r in FIG12[:-1]), 1))
    checks.append(monotone("7 Hz severity of stick-slip: time fraction in slip vs I2/I1 = 0, "
                           "0.1, 0.2, 0.4", [slip_time[r] for r in FIG12], "decreasing",
                           strict=False).documented(
        "the paper does not define severity; read as the time fraction in slip it falls "
        "from I2/I1 = 0 to 0.4 but rises between 0.1 and 0.2 (peak slip speed rises with "
        "I2, as Sec. 6.2 itself says)"))
    checks.append(reported("7 Hz: peak |delta1_dot| (rad/s) vs I2/I1 = 0, 0.1, 0.2, 0.4 "
                           "(Sec. 6.2: slip speed higher with I2 > 0)",
                           fmt_seq(peak_speed[r] for r in FIG12), sanity="orbits converged"))
    checks.append(reported("7 Hz: stops (entries into stick) per cycle vs I2/I1 = 0, 0.1, 0.2, "
                           "0.4", fmt_seq(stops[r] for r in FIG12), sanity="orbits converged"))

    # ---- Fig 13: frequency responses
    sweeps, bands = {}, {}
    for ratio in RATIOS:
        if ratio == 0.0:
            cm = model("bilinear")
            fixed: dict[str, str] = {}
        else:
            cm = model("driveline")
            fixed = {"I2": f"{ratio}*I1"}
        sweeps[ratio] = pwsys.sweep(cm, "f", FREQS, params=fixed)
        bands[ratio] = pwsys.boundaries(cm, "f", 0.5, 45.0, params=fixed, num=200)
    unconverged = sum(not p.converged for s in sweeps.values() for p in s.points)
    checks.append(equal(f"sweep orbits not converged (of {len(RATIOS) * len(FREQS)})",
                        unconverged, 0))
    slips = {r: np.array([p.transitions_per_period > 0 for p in s.points])
             for r, s in sweeps.items()}
    linear = {r: np.array([bands[r].contains(f) for f in FREQS]) for r in RATIOS}
    mism = sum(int(np.sum(slips[r] != linear[r])) for r in RATIOS)
    checks.append(equal("sweep orbits whose stick/slip disagrees with linear theory", mism, 0))
    checks.append(monotone("linear-theory stick-slip width (Hz) vs I2/I1 = 0, 0.01, 0.1, 0.2, "
                           "0.4", [width_of(bands[r]) for r in RATIOS], "decreasing",
                           strict=True))
    step = FREQS[1] - FREQS[0]
    checks.append(monotone("nonlinear stick-slip width on the sweep grid (Hz) vs I2/I1",
                           [float(slips[r].sum() * step) for r in RATIOS], "decreasing",
                           strict=False))
    common = ~np.any([slips[r] | linear[r] for r in RATIOS], axis=0)
    p2p = np.array([sweeps[r].metric("delta2", "max") - sweeps[r].metric("delta2", "min")
                    for r in RATIOS])[:, common]
    violations = int(np.sum(np.diff(p2p, axis=0) >= 0))
    checks.append(greater_than("sweep frequencies in pure stick for every I2", common.sum(),
                               0))
    checks.append(equal(f"pure-stick regime: frequencies where max-to-min of delta2 does not "
                        f"fall as I2 grows (of {int(common.sum())})", violations, 0))
    peaks = [float(np.nanmax(sweeps[r].metric("delta2", "max"))) for r in RATIOS]
    checks.append(monotone("stick-slip regime: peak of max delta2 (rad) vs I2/I1", peaks,
                           "increasing", strict=True))
    sat = model("bilinear").defaults["Tsf"] / model("bilinear").defaults["K"]
    checks.append(at_most("bilinear: |peak max delta2 / (Tsf/K) - 1| (flat top)",
                          abs(peaks[0] / sat - 1), BOUND))
    _plot_inertia(fig_path, hist, sweeps, bands)
    return checks


def _plot_inertia(fig_path: Path, hist: dict, sweeps: dict, bands: dict) -> None:
    fig, axes = figure(2, 2, width=12.0, height=7.4)
    for k, ratio in enumerate(FIG12):
        run = hist[ratio]
        for row, name in ((0, "delta1_dot"), (1, "delta2")):
            ax = axes[row][0]
            ax.plot(run.t, run[name], **LINES[k], label=_label(ratio))
    axes[0][0].set_ylabel("delta1_dot (rad/s)")
    axes[0][0].set_title(f"Fig 12: time histories at {F:g} Hz (two periods of the steady "
                         "state)")
    axes[0][0].legend(loc="upper right")
    axes[1][0].set_ylabel("delta2 (rad)")
    axes[1][0].set_xlabel("t (s)")
    for k, ratio in enumerate(RATIOS):
        res = sweeps[ratio]
        style = dict(LINES[k])
        mk = MARKERS[k] if k in (0, 2) else None
        kw = ({"ls": "none", "marker": mk, "color": "k", "ms": 3.5, "mfc": "none"} if mk
              else style)
        for stat in ("max", "min"):
            axes[0][1].plot(res.values, res.metric("delta2", stat), **kw,
                            label=_label(ratio) if stat == "max" else None)
        axes[1][1].plot(res.values, res.metric("delta2", "rms"), **kw, label=_label(ratio))
        for lo, hi in bands[ratio].intervals:
            for ax in (axes[0][1], axes[1][1]):
                ax.axvspan(lo, hi, color="0.5", alpha=0.06, lw=0, zorder=0)
                for e in (lo, hi):
                    if 0.5 < e < 45.0:
                        ax.axvline(e, color="0.6", lw=0.6, ls=style["ls"], zorder=0)
    axes[0][1].set_ylabel("delta2 max / min (rad)")
    axes[0][1].set_title("Fig 13a: steady-state max and min (shaded: stick-slip, linear "
                         "theory)")
    axes[0][1].legend(fontsize=7)
    axes[1][1].set_ylabel("delta2 rms (rad)")
    axes[1][1].set_xlabel("f (Hz)")
    axes[1][1].set_title("Fig 13b: rms")
    save(fig, fig_path, "Figs 12-13: effect of the secondary inertia I2")
