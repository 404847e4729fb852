"""Cases 8-9 -- Sec. 7: the benchmark systems of Ferri & Heck (Figs 17-18) and Hartung et al.
(Fig 20)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

import pwsys
from pwsys import SweepResult

from ..common import LINES, figure, model, one_period, save, shade, width_of
from ..registry import Check, at_most, equal, monotone, register, reported

# ------------------------------------------------------------------ Ferri & Heck
FH_CASES = {"Fig 17": {}, "Fig 18": {"p": 0.2, "r": 0.05}}   # (f, p, r) = (2, .5, .2), (2, .2, .05)
FH_OMEGA = np.linspace(0.5, 2.0, 61)           # discontinuous model, 0.025 steps
FH_SMOOTH_OMEGA = FH_OMEGA[::5]                # smoothed models (LSODA), 0.125 steps
FH_SIGMAS = (10.0, 50.0)
FH_17B = 0.94                                  # omega of the Fig 17b time histories
EXACT = 1e-9          # pure stick: the nonlinear orbit is the linear one (rounding level)
EDGE_MARGIN = 0.03    # omega distance from a linear-theory edge for the exact comparisons
SMOOTH_MARGIN = 0.05  # ... and for the smoothed-vs-discontinuous comparison
WITHIN = 0.05         # "within 5 %" (Sec. 7, of the sigma = 10 vs 50 difference at 0.94)


def fh_linear_amplitude(p: Mapping[str, float], w: np.ndarray) -> np.ndarray:
    """Blade amplitude with the damper stuck: ``f / |1 + p - w^2 + 2 i zeta w|`` (eq 50)."""
    return p["f"] / np.abs(1.0 + p["p"] - w**2 + 2j * p["zeta"] * w)


def _half(res: SweepResult, name: str) -> np.ndarray:
    return 0.5 * (res.metric(name, "max") - res.metric(name, "min"))


def _away(w: np.ndarray, intervals: list[list[float]], margin: float) -> np.ndarray:
    edges = [e for iv in intervals for e in iv]
    return np.array([all(abs(x - e) > margin for e in edges) for x in w], dtype=bool)


@register("fig17_18_ferri_heck", 8, "Figs 17-18: Ferri & Heck friction damper")
def fig17_18_ferri_heck(fig_path: Path) -> list[Check]:
    """Ferri & Heck's friction damper (eqs 49-50, models/ferri_heck.yaml) for (f, p, r) =
    (2, 0.5, 0.2) (Fig 17) and (2, 0.2, 0.05) (Fig 18): frequency responses of the blade
    amplitude (max - min)/2 of y2, discontinuous and smoothed (sigma = 10, 50;
    validation/models/ferri_heck_smooth.yaml, LSODA), with the pure-stick solution and
    the linear-theory stick-slip band.

    Checked: outside the band (by 0.03) the nonlinear orbit equals the pure-stick
    linear solution (1e-9, a tolerance-free invariant); inside it the damper slips
    both ways; sigma = 50 is within 5 % of the discontinuous response away from the
    transition regions (by 0.05), the 5 % being the paper's own bound for the sigma
    = 10 vs 50 difference at omega = 0.94 (Fig 17b), also checked. zeta = 0.05 is not
    from the paper and Ferri & Heck's own curves (the squares of Figs 17-18) are not
    available here, so the match with their results is not checked.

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
    disc = model("ferri_heck")
    smooth_model = model("ferri_heck_smooth")
    plots = {}
    for tag, fixed in FH_CASES.items():
        p = disc.parameters(fixed)
        band = pwsys.boundaries(disc, "omega", 0.3, 2.5, mode="stick", params=fixed)
        res = pwsys.sweep(disc, "omega", FH_OMEGA, params=fixed)
        amp = _half(res, "y2")
        lin = fh_linear_amplitude(p, FH_OMEGA)
        smooth = {s: pwsys.sweep(smooth_model, "omega", FH_SMOOTH_OMEGA,
                                 params={**fixed, "sigma": s})
                  for s in FH_SIGMAS}
        bad = sum(not q.converged for q in res.points)
        bad_s = sum(not q.converged for s in smooth.values() for q in s.points)
        checks.append(equal(f"{tag}: orbits not converged (discontinuous {len(FH_OMEGA)}, "
                            f"smoothed {len(FH_SIGMAS) * len(FH_SMOOTH_OMEGA)})", bad + bad_s,
                            0))
        inside = np.array([band.contains(w) for w in FH_OMEGA])
        away = _away(FH_OMEGA, band.intervals, EDGE_MARGIN)
        out = away & ~inside
        checks.append(at_most(f"{tag}: outside the stick-slip band, |amplitude - pure-stick "
                              "solution| / pure-stick solution", float(np.max(
                                  np.abs(amp[out] - lin[out]) / lin[out])), EXACT))
        two_way = np.array([q.entries_per_period.get("slip_pos", 0) >= 1
                            and q.entries_per_period.get("slip_neg", 0) >= 1
                            for q in res.points])
        checks.append(equal(f"{tag}: orbits inside the band (by {EDGE_MARGIN}) without slip "
                            f"both ways (of {int((away & inside).sum())})",
                            int(np.sum(away & inside & ~two_way)), 0))
        creep = out & np.array([q.transitions_per_period > 0 for q in res.points])
        frac = max((1.0 - res.points[i].mode_fraction["stick"] for i in np.flatnonzero(creep)),
                   default=0.0)
        checks.append(reported(f"{tag}: orbits outside the band that graze |Gamma| = 1 "
                               "(count; largest time fraction in slip; y1 is arbitrary in "
                               "stick)", f"{int(creep.sum())}; {frac:.2g}", True,
                               "values listed"))
        idx = np.searchsorted(FH_OMEGA, FH_SMOOTH_OMEGA)
        keep = _away(FH_SMOOTH_OMEGA, band.intervals, SMOOTH_MARGIN)
        for s in FH_SIGMAS:
            dev = np.abs(_half(smooth[s], "y2") - amp[idx]) / amp[idx]
            if s == 50.0:
                checks.append(at_most(f"{tag}: sigma = 50 vs discontinuous amplitude, away "
                                      f"from the edges (by {SMOOTH_MARGIN}), max relative "
                                      "difference", float(np.max(dev[keep])), WITHIN))
            else:
                checks.append(reported(f"{tag}: sigma = 10 vs discontinuous amplitude, same "
                                       "points, max relative difference",
                                       float(np.max(dev[keep]))))
        plots[tag] = (p, band, res, amp, smooth)
    # Fig 17b: time histories at omega = 0.94.
    hm_d = disc.numeric({"omega": FH_17B})
    orb_d = pwsys.steady_state(hm_d)
    hist = {"discontinuous": one_period(hm_d, orb_d)}
    amps = {"discontinuous": 0.5 * (orb_d.outputs["y2"].max - orb_d.outputs["y2"].min)}
    for s in FH_SIGMAS:
        hm_s = smooth_model.numeric({"omega": FH_17B, "sigma": s})
        orb_s = pwsys.steady_state(hm_s)
        hist[f"sigma = {s:g}"] = one_period(hm_s, orb_s)
        amps[f"sigma = {s:g}"] = 0.5 * (orb_s.outputs["y2"].max - orb_s.outputs["y2"].min)
    checks.append(at_most(f"Fig 17b, omega = {FH_17B}: |amplitude(sigma = 10) - amplitude("
                          "sigma = 50)| / amplitude(sigma = 50)",
                          abs(amps["sigma = 10"] - amps["sigma = 50"]) / amps["sigma = 50"],
                          WITHIN))
    checks.append(reported(f"Fig 17b, omega = {FH_17B}: |amplitude(sigma = 50) - "
                           "discontinuous| / discontinuous", abs(amps["sigma = 50"] - amps[
                               "discontinuous"]) / amps["discontinuous"]))
    _plot_fh(fig_path, plots, hist)
    return checks


def _plot_fh(fig_path: Path, plots: dict, hist: dict) -> None:
    fig, axes = figure(1, 3, width=14.0, height=4.2)
    fine = np.linspace(0.5, 2.0, 400)
    for ax, (tag, (p, band, _res, amp, smooth)) in zip(axes[0][[0, 2]], plots.items(),
                                                     strict=True):
        shade(ax, band.intervals, label="stick-slip (linear theory)")
        ax.plot(fine, fh_linear_amplitude(p, fine), color="0.6", lw=0.8)
        ax.plot(FH_OMEGA[::2], fh_linear_amplitude(p, FH_OMEGA[::2]), "x", color="k", ms=4,
                label="pure stick solution")
        ax.plot(FH_OMEGA, amp, "o", mfc="none", mec="k", ms=3.5, label="discontinuous model")
        ax.plot(smooth[50.0].values, _half(smooth[50.0], "y2"), **LINES[0],
                label="smoothed, sigma = 50")
        ax.plot(smooth[10.0].values, _half(smooth[10.0], "y2"), **LINES[1],
                label="smoothed, sigma = 10")
        ax.set_ylim(0, 1.6 * float(np.max(amp)))
        ax.set_xlabel("omega (forcing / blade natural frequency)")
        ax.set_ylabel("blade amplitude (max - min)/2 of y2")
        ax.set_title(f"{tag}{'a' if tag == 'Fig 17' else ''}: (f, p, r) = "
                     f"({p['f']:g}, {p['p']:g}, {p['r']:g}), zeta = {p['zeta']:g} (chosen)")
        ax.legend(loc="upper right")
    ax = axes[0][1]
    for k, (label, run) in enumerate(hist.items()):
        ax.plot(run.t - run.t[0], run["y2"], **LINES[[0, 1, 3][k]], label=label)
    ax.set_xlabel("t (one period of the steady state)")
    ax.set_ylabel("y2")
    ax.set_title(f"Fig 17b: time histories at omega = {FH_17B}")
    ax.legend()
    save(fig, fig_path, "Figs 17-18: Ferri & Heck's friction damper (eqs 49-50)")


# ------------------------------------------------------------------ Hartung et al.
RHO = (1.0, 4.0, 8.0)                 # friction levels (chosen; the paper gives none)
H_OMEGA = np.linspace(0.2, 3.0, 57)   # 0.05 steps


def hartung_linear_amplitude(p: Mapping[str, float], w: np.ndarray) -> np.ndarray:
    """Body-1 amplitude with body 2 stuck: ``k / |1 + k - m w^2 + i c w|`` (eq 51)."""
    return p["k"] / np.abs(1.0 + p["k"] - p["m"] * w**2 + 1j * p["c"] * w)


@register("fig20_hartung", 9, "Fig 20: Hartung et al.'s absorber at three friction levels")
def fig20_hartung(fig_path: Path) -> list[Check]:
    """Hartung et al.'s vibration absorber with dry friction (eqs 51-52,
    models/hartung.yaml) at three friction levels rho_s = 1, 4, 8 (chosen: the paper
    gives no values; with the model's defaults the stick-slip band vanishes above rho_s
    = 7.14): frequency responses of body 1's amplitude over omega = 0.2-3.

    Paper's claims (Fig 20, qualitative): as the friction grows the stick-slip motion is
    suppressed and finally the system degenerates into a linear sdof system. Checked:
    the linear-theory band and the number of stick-slip orbits shrink strictly with
    rho_s, to none at rho_s = 8; the largest deviation from the linear (stuck) response
    shrinks strictly; tolerance-free, every pure-stick orbit equals the linear solution
    (1e-9) and the nonlinear orbits slip exactly where linear theory says. The smoothed
    curves of Fig 20 are not reproduced (no smoothed Hartung model here).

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
    hart = model("hartung")
    data = {}
    for rho in RHO:
        p = hart.parameters({"rho_s": rho})
        res = pwsys.sweep(hart, "omega", H_OMEGA, params={"rho_s": rho})
        band = pwsys.boundaries(hart, "omega", 0.2, 3.0, mode="stick",
                                params={"rho_s": rho}, num=400)
        data[rho] = (p, res, band)
    checks.append(equal(f"orbits not converged (of {len(RHO) * len(H_OMEGA)})",
                        sum(not q.converged for _, r, _ in data.values() for q in r.points), 0))
    widths = [width_of(b) for _, _, b in data.values()]
    checks.append(monotone("linear-theory stick-slip width vs rho_s = 1, 4, 8", widths,
                           "decreasing", strict=True))
    slips = {rho: np.array([q.transitions_per_period > 0 for q in r.points])
             for rho, (_, r, _) in data.items()}
    checks.append(monotone("stick-slip orbits on the sweep grid vs rho_s",
                           [int(s.sum()) for s in slips.values()], "decreasing", strict=True))
    checks.append(equal("rho_s = 8: stick-slip orbits", int(slips[8.0].sum()), 0))
    mism = sum(int(np.sum(slips[rho] != np.array([b.contains(w) for w in H_OMEGA])))
               for rho, (_, _, b) in data.items())
    checks.append(equal("orbits whose stick/slip disagrees with linear theory", mism, 0))
    devs, stick_err = [], 0.0
    for rho, (p, res, _) in data.items():
        amp = _half(res, "xi1")
        lin = hartung_linear_amplitude(p, H_OMEGA)
        dev = np.abs(amp - lin) / lin
        devs.append(float(np.max(dev)))
        if (~slips[rho]).any():
            stick_err = max(stick_err, float(np.max(dev[~slips[rho]])))
    checks.append(monotone("largest |amplitude - linear| / linear vs rho_s", devs,
                           "decreasing", strict=True))
    checks.append(at_most("pure-stick orbits: |amplitude - linear sdof solution| / linear",
                          stick_err, EXACT))
    _plot_hartung(fig_path, data)
    return checks


def _plot_hartung(fig_path: Path, data: dict) -> None:
    fig, axes = figure(1, 3, width=14.0, height=4.0)
    fine = np.linspace(0.2, 3.0, 500)
    for ax, (rho, (p, res, band)), tag in zip(axes[0], data.items(), "abc", strict=True):
        shade(ax, band.intervals, label="stick-slip (linear theory)")
        ax.plot(fine, hartung_linear_amplitude(p, fine), color="0.6", lw=0.8)
        ax.plot(H_OMEGA[::2], hartung_linear_amplitude(p, H_OMEGA[::2]), "x", color="k",
                ms=4, label="pure stick solution")
        ax.plot(H_OMEGA, _half(res, "xi1"), "o", mfc="none", mec="k", ms=3.5,
                label="discontinuous model")
        ax.set_xlabel("omega")
        ax.set_ylabel("amplitude of xi1")
        ax.set_title(f"({tag}) rho_s = {rho:g}")
        ax.legend(loc="upper right")
    save(fig, fig_path, "Fig 20: Hartung et al.'s absorber, increasing friction "
                        "(m = k = 1, c = 0.1: chosen)")
