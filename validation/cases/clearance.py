"""Case 10 -- the gear pair with backlash: linear without impacts, energy balance with them."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

import pwsys
from pwsys import BoundaryResult, SweepResult

from ..common import (
    LINES,
    exact_work,
    figure,
    model,
    one_period,
    save,
    segment_end_output,
    segment_work,
    shade,
)
from ..registry import Check, at_most, equal, register, reported

EXACT = 1e-9                         # closed forms and the energy balance: rounding level
F1_SMALL = 0.05                      # single-sided contact loss band (the model's header)
OMEGA = np.linspace(0.3, 2.0, 69)    # rad/s, 0.025 steps
T_ENERGY = 40.0                      # s of the energy-balance runs


def linear_orbit(p: Mapping[str, float], w: float) -> tuple[float, float, float]:
    """Drive-flank contact only: mean ``b + F0/k``, amplitude ``F1/|k - m w^2 + i c w|``,
    phase lag ``psi`` of ``x = mean + A cos(w t - psi)``."""
    z = complex(p["k"] - p["m"] * w**2, p["c"] * w)
    return p["b"] + p["F0"] / p["k"], p["F1"] / abs(z), float(np.angle(z))


def contact_loss_edges(p: Mapping[str, float]) -> np.ndarray:
    """omega where ``|X(omega)| = F0/k``: in ``s = omega^2``,
    ``m^2 s^2 + (c^2 - 2 k m) s + k^2 - (k F1/F0)^2 = 0``."""
    m, c, k = p["m"], p["c"], p["k"]
    s = np.roots([m**2, c**2 - 2 * k * m, k**2 - (k * p["F1"] / p["F0"]) ** 2])
    return np.sort(np.sqrt(s.real))


@register("clearance", 10, "gear pair with backlash: linear without impacts, energy balance")
def clearance(fig_path: Path) -> list[Check]:
    """The 1dof backlash oscillator (models/clearance.yaml; not from the paper, whose
    Sec. 5.6 names the clearance nonlinearity as the next piecewise-linear application).

    Without impacts (F1 = 0.05, sweep over omega = 0.3-2): every orbit that keeps the
    drive-flank contact equals the linear oscillator's closed form about x = b + F0/k
    (amplitude, mean, rms to 1e-9); the contact-loss edges of ``boundaries`` equal the
    closed-form roots of |X(omega)| = F0/k (1e-9); inside that band every orbit impacts
    (the linear one would leave contact); outside it the linear orbit, started from its
    closed form, is a periodic orbit (impacting orbits found there by continuation
    coexist with it). With impacts (the defaults: double-sided; and omega = 1 in the
    single-sided band) the energy balance E(t1) - E(t0) = int (power_in - power_loss) dt
    closes to 1e-9, the work integrated exactly per flow segment (Gauss-Legendre on
    z(t) = expm(M (t - t0)) z0).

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
    clr = model("clearance")
    fixed = {"F1": F1_SMALL}
    p = clr.parameters(fixed)
    band = pwsys.boundaries(clr, "omega", 0.3, 2.0, mode="contact_pos", params=fixed)
    ref = contact_loss_edges(p)
    got = np.array([e for iv in band.intervals for e in iv])
    err = float(np.max(np.abs(got - ref))) if got.shape == ref.shape else np.nan
    checks.append(at_most("contact-loss edges of boundaries vs closed-form roots of |X| = "
                          "F0/k, max |difference|", err, EXACT, "rad/s"))

    res = pwsys.sweep(clr, "omega", OMEGA, params=fixed)
    checks.append(equal(f"sweep orbits not converged (of {len(OMEGA)})",
                        sum(not q.converged for q in res.points), 0))
    impacts = np.array([q.transitions_per_period > 0 for q in res.points])
    inside = np.array([band.contains(w) for w in OMEGA])
    errs = []
    for q, imp in zip(res.points, impacts, strict=True):
        if imp or not q.converged:
            continue
        mean, amp, _ = linear_orbit(p, q.value)
        x = q.outputs["x"]
        errs.append(max(abs(0.5 * (x["max"] - x["min"]) - amp) / amp,
                        abs(x["mean"] - mean) / mean,
                        abs(x["rms"] - np.sqrt(mean**2 + amp**2 / 2))
                        / np.sqrt(mean**2 + amp**2 / 2)))
    checks.append(at_most(f"no-impact orbits ({len(errs)}): amplitude, mean, rms vs the linear "
                          "closed form, worst relative error", max(errs, default=np.nan), EXACT))
    checks.append(equal(f"orbits inside the contact-loss band without impacts (of "
                        f"{int(inside.sum())})", int(np.sum(inside & ~impacts)), 0))
    outside_imp = np.flatnonzero(~inside & impacts)
    not_linear = 0
    for i in outside_imp:
        w = float(OMEGA[i])
        mean, amp, psi = linear_orbit(p, w)
        x0 = np.array([mean + amp * np.cos(-psi), -amp * w * np.sin(-psi)])
        orbit = pwsys.steady_state(clr, params={**fixed, "omega": w},
                                   guess=(x0, "contact_pos"))
        if not (orbit.converged and orbit.transitions_per_period == 0):
            not_linear += 1
    checks.append(reported("impacting orbits found outside the band by continuation "
                           "(omega)", "[" + ", ".join(f"{OMEGA[i]:.3g}" for i in outside_imp)
                           + "]", True, "values listed"))
    checks.append(equal("of those, frequencies where the linear orbit (from its closed form) "
                        "is not a no-impact periodic orbit", not_linear, 0))

    energy = {}
    for label, params in (("defaults (F1 = 0.2, omega = 0.6, double-sided)", {}),
                          ("F1 = 0.05, omega = 1 (single-sided)", {**fixed, "omega": 1.0})):
        hm = clr.numeric(params)
        run = pwsys.simulate(hm, T_ENERGY, dt_out=0.02)
        work = exact_work(hm, run)
        e = run["energy"]
        change = float(e[-1] - e[0])
        scale = max(float(np.max(np.abs(e))), abs(work))
        checks.append(reported(f"{label}: contact changes in {T_ENERGY:g} s",
                               len(run.transitions), run.completed and len(run.transitions) > 0,
                               "completed, > 0"))
        checks.append(at_most(f"{label}: |E(t1) - E(0) - exact work| / max(|E|, |work|)",
                              abs(change - work) / scale, EXACT))
        energy[label] = (hm, run)

    hm0 = clr.numeric()
    orbit0 = pwsys.steady_state(hm0)
    _plot(fig_path, p, band, res, energy, (hm0, orbit0))
    return checks


def _plot(fig_path: Path, p: Mapping[str, float], band: BoundaryResult, res: SweepResult,
          energy: dict, orbit_data: tuple) -> None:
    fig, axes = figure(1, 3, width=14.0, height=4.2)
    ax = axes[0][0]
    shade(ax, band.intervals, label="contact loss (linear theory)")
    fine = np.linspace(0.3, 2.0, 500)
    lin = np.array([linear_orbit(p, w)[:2] for w in fine])
    ax.plot(fine, lin[:, 0] + lin[:, 1], **LINES[0], label="linear closed form, max / min")
    ax.plot(fine, lin[:, 0] - lin[:, 1], **LINES[0])
    ax.plot(res.values, res.metric("x", "max"), "o", mfc="none", mec="k", ms=3.5,
            label="nonlinear orbit, max / min")
    ax.plot(res.values, res.metric("x", "min"), "o", mfc="none", mec="k", ms=3.5)
    ax.axhline(p["b"], color="0.5", ls="--", lw=0.8, label="x = b (contact edge)")
    lo = float(np.nanmin(res.metric("x", "min")))
    hi = float(np.nanmax(res.metric("x", "max")))
    ax.set_ylim(lo - 0.1 * (hi - lo), hi + 0.25 * (hi - lo))
    ax.set_xlabel("omega (rad/s)")
    ax.set_ylabel("x (m)")
    ax.set_title(f"(a) frequency response, F1 = {F1_SMALL}")
    ax.legend(loc="upper right")
    hm0, orbit0 = orbit_data
    run = one_period(hm0, orbit0, periods=1, samples=3001)
    ax = axes[0][1]
    ax.plot(run["x"], run["v"], **LINES[0])
    b = hm0.parameter_values()["b"]
    for s in (b, -b):
        ax.axvline(s, color="0.5", ls="--", lw=0.8)
    ax.set_xlabel("x (m)  (dashed: x = +-b)")
    ax.set_ylabel("v (m/s)")
    ax.set_title("(b) double-sided impacts: steady state at the defaults")
    ax = axes[0][2]
    for k, (label, (hm, run)) in enumerate(energy.items()):
        ends = np.array([seg.t1 for seg in run.segments])
        work = np.cumsum([segment_work(hm, seg) for seg in run.segments])
        e_end = np.array([segment_end_output(hm, seg, "energy") for seg in run.segments])
        e0 = run["energy"][0]
        ax.plot(run.t, run["energy"] - e0, **LINES[2 * k], label=f"E(t) - E(0): {label}")
        ax.plot(ends, work, "o" if k == 0 else "x", mfc="none", color="k", ms=4,
                label="exact work at each contact change")
        ax.plot([], [], " ", label=f"   max |E - E0 - W| = "
                f"{np.max(np.abs(e_end - e0 - work)):.1e}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("energy (J)")
    ax.set_title("(c) energy balance with impacts")
    ax.legend(fontsize=6.5, loc="upper left")
    save(fig, fig_path, "Gear pair with backlash (models/clearance.yaml)")
