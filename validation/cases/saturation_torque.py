"""Case 7 -- Figs 14-15, Sec. 6.3: the effect of the saturation friction torque Tsf."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import pwsys

from ..common import (
    LINES,
    MARKERS,
    figure,
    model,
    one_period,
    save,
    slips_per_period,
    width_of,
)
from ..registry import Check, equal, monotone, register, reported

TSF = (250.0, 350.0, 450.0, 550.0)    # N m, Figs 14-15
FREQS = np.linspace(1.0, 40.0, 79)    # Hz
SLIPS_10HZ = {250.0: 2, 450.0: 1}     # Fig 15a, as stated in Sec. 6.3
# Fig 14's key: diamonds 250, dashed 350, crosses 450, solid 550.
FIG14_STYLE = [{"ls": "none", "marker": MARKERS[2], "color": "k", "ms": 3.5, "mfc": "none"},
               LINES[1],
               {"ls": "none", "marker": MARKERS[1], "color": "k", "ms": 3.5},
               LINES[0]]


@register("fig14_15_saturation_torque", 7, "Figs 14-15: effect of the saturation torque Tsf")
def fig14_15_saturation_torque(fig_path: Path) -> list[Check]:
    """The effect of Tsf = 250, 350, 450, 550 N m (Sec. 6.3) on the driveline (Table 1,
    I2 = 0.02): steady-state frequency responses of delta2 over 1-40 Hz (Fig 14) and the
    time histories at 10 and 8 Hz (Fig 15).

    The paper's numbers: at 10 Hz, Tsf = 250 N m gives 2 slips per cycle and 450 N m
    gives 1 (exact counts). Its qualitative claims: the stick-slip regime narrows as Tsf
    grows (linear theory strictly, the nonlinear sweep on its grid non-increasing) "but
    the peak amplitude increases" (peak of max delta2, strictly); the severity of the
    stick-slip decreases at 10 and 8 Hz, "Tsf first reduces the slip velocity and its
    duration, then the number of slips" (read as: time fraction in slip and peak
    |delta1_dot| do not increase with Tsf). The slips per cycle at 8 Hz are reported.
    Tolerance-free: every orbit converges and slips exactly where linear theory says.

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
    stats: dict[tuple[float, float], tuple[float, float, float]] = {}
    hist = {}
    for f in (10.0, 8.0):
        for tsf in TSF:
            hm = drive.numeric({"f": f, "Tsf": tsf})
            orbit = pwsys.steady_state(hm)
            s = orbit.outputs["delta1_dot"]
            stats[(f, tsf)] = (slips_per_period(orbit) if orbit.converged else np.nan,
                               1.0 - orbit.mode_fraction["stick"], max(s.max, -s.min))
            hist[(f, tsf)] = one_period(hm, orbit, periods=2, dt=5e-5)
    for tsf, n in SLIPS_10HZ.items():
        checks.append(equal(f"Fig 15a, 10 Hz, Tsf = {tsf:g} N m: slips per cycle",
                            stats[(10.0, tsf)][0], n))
    checks.append(reported("Fig 15b, 8 Hz: slips per cycle for Tsf = 250, 350, 450, 550",
                           "[" + ", ".join(f"{stats[(8.0, t)][0]:g}" for t in TSF) + "]",
                           all(np.isfinite(stats[(8.0, t)][0]) for t in TSF),
                           "orbits converged"))
    for f in (10.0, 8.0):
        checks.append(monotone(f"{f:g} Hz severity: time fraction in slip vs Tsf",
                               [stats[(f, t)][1] for t in TSF], "decreasing", strict=False))
        peak = monotone(f"{f:g} Hz severity: peak |delta1_dot| (rad/s) vs Tsf",
                        [stats[(f, t)][2] for t in TSF], "decreasing", strict=False)
        if f == 10.0:
            peak = peak.documented(
                "Sec. 6.3 says Tsf first reduces the slip velocity and its duration, then "
                "the number of slips; at 10 Hz the number of slips drops first (2 to 1 "
                "between 250 and 350 N m) while the peak slip speed rises")
        checks.append(peak)

    sweeps = {t: pwsys.sweep(drive, "f", FREQS, params={"Tsf": t}) for t in TSF}
    bands = {t: pwsys.boundaries(drive, "f", 0.5, 45.0, params={"Tsf": t}, num=200)
             for t in TSF}
    checks.append(equal(f"sweep orbits not converged (of {len(TSF) * len(FREQS)})",
                        sum(not p.converged for s in sweeps.values() for p in s.points), 0))
    slips = {t: np.array([p.transitions_per_period > 0 for p in s.points])
             for t, s in sweeps.items()}
    mism = sum(int(np.sum(slips[t] != np.array([bands[t].contains(f) for f in FREQS])))
               for t in TSF)
    checks.append(equal("sweep orbits whose stick/slip disagrees with linear theory", mism, 0))
    checks.append(monotone("linear-theory stick-slip width (Hz) vs Tsf",
                           [width_of(bands[t]) for t in TSF], "decreasing", strict=True))
    step = FREQS[1] - FREQS[0]
    checks.append(monotone("nonlinear stick-slip width on the sweep grid (Hz) vs Tsf",
                           [float(slips[t].sum() * step) for t in TSF], "decreasing",
                           strict=False))
    checks.append(monotone("peak of max delta2 (rad) vs Tsf",
                           [float(np.nanmax(sweeps[t].metric("delta2", "max"))) for t in TSF],
                           "increasing", strict=True))
    _plot(fig_path, sweeps, bands, hist)
    return checks


def _plot(fig_path: Path, sweeps: dict, bands: dict, hist: dict) -> None:
    fig, axes = figure(2, 3, width=14.0, height=7.0)
    for k, tsf in enumerate(TSF):
        res = sweeps[tsf]
        kw = FIG14_STYLE[k]
        lab = f"Tsf = {tsf:g} N m"
        axes[0][0].plot(res.values, res.metric("delta2", "max"), **kw, label=lab)
        axes[0][0].plot(res.values, res.metric("delta2", "min"), **kw)
        axes[1][0].plot(res.values, res.metric("delta2", "rms"), **kw, label=lab)
        for lo, hi in bands[tsf].intervals:
            for ax in (axes[0][0], axes[1][0]):
                ax.axvspan(lo, hi, color="0.5", alpha=0.06, lw=0, zorder=0)
        for col, f in ((1, 10.0), (2, 8.0)):
            run = hist[(f, tsf)]
            axes[0][col].plot(run.t, run["delta1_dot"], **LINES[k], label=lab)
            axes[1][col].plot(run.t, run["delta2"], **LINES[k], label=lab)
    axes[0][0].set_title("Fig 14a: steady-state max / min of delta2 (shaded: stick-slip)")
    axes[0][0].set_ylabel("delta2 max / min (rad)")
    axes[0][0].legend()
    axes[1][0].set_title("Fig 14b: rms")
    axes[1][0].set_ylabel("delta2 rms (rad)")
    axes[1][0].set_xlabel("f (Hz)")
    for col, f in ((1, 10.0), (2, 8.0)):
        axes[0][col].set_title(f"Fig 15{'ab'[col - 1]}: {f:g} Hz, two periods of the "
                               "steady state")
        axes[0][col].set_ylabel("delta1_dot (rad/s)")
        axes[1][col].set_ylabel("delta2 (rad)")
        axes[1][col].set_xlabel("t (s)")
    axes[0][1].legend(loc="upper right")
    save(fig, fig_path, "Figs 14-15: effect of the saturation friction torque Tsf")
