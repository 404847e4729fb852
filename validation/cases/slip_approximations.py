"""Case 4 -- Figs 9-10, eqs 36-48: approximate analytical solutions of a positive slip."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

import pwsys
from pwsys import Trajectory, Transition

from ..common import LINES, figure, model, one_period, save
from ..registry import Check, at_most, register, reported

F = 7.0                 # Hz (Table 1 example frequency; the paper does not say for Figs 9-10)
RATIOS = (0.005, 0.01)  # I2/I1 of Fig 9 and Fig 10
DT = 1e-5               # s, samples of the numerical solution
GOOD = 0.10             # "good agreement" of an approximation: max error <= 10 % of the scale
EXACT = 1e-9            # eq 41 with the exponent of eq 38 is the exact bilinear solution


def eq41(tau: np.ndarray, tc: float, V: float, p: Mapping[str, float],
         exponent_inertia: float | None = None) -> np.ndarray:
    """Slip speed of the bilinear model in positive slip from ``t = tc`` (eqs 36-41).

    ``I1e d1'' + C d1' = (Tm - Tsf) + Tpe sin(w t)`` with ``d1'(tc) = V`` (the eq-40
    jump); ``phi_c = w tc`` (eq 37b, modulo 2 pi), ``a0, a1, a2`` of eq (39). The
    homogeneous exponent is ``C / I1e`` (eq 38); ``exponent_inertia = I1`` gives eq (41)
    as printed, ``exp(-(C/I1) t)``.
    """
    I1, I3, C = p["I1"], p["I3"], p["C"]
    I1e = I1 * I3 / (I1 + I3)
    Tpe = p["Tp"] * I3 / (I1 + I3)
    w = 2.0 * np.pi * p["f"]
    phi = w * tc
    den = I1e**2 * w**2 + C**2
    a0 = (p["Tm"] - p["Tsf"]) / C
    a1 = Tpe * (C * np.sin(phi) - I1e * w * np.cos(phi)) / den
    a2 = Tpe * (C * np.cos(phi) + I1e * w * np.sin(phi)) / den
    lam = C / (I1e if exponent_inertia is None else exponent_inertia)
    return (V - a0 - a1) * np.exp(-lam * tau) + a0 + a1 * np.cos(w * tau) + a2 * np.sin(w * tau)


def eq46_eq48(tau: np.ndarray, V: float, p: Mapping[str, float]
              ) -> tuple[np.ndarray, np.ndarray]:
    """``delta2`` (eq 46) and ``delta1_dot`` (eq 48) in positive slip, ``I2 << I1, I3``.

    Eq (46) is printed with ``delta2_dot`` on its left-hand side; its right-hand side
    (mean ``Tsf/K``, ``delta2(0) = Tsf/K``, ``delta2'(0) = V``) is the solution of eq (44)
    for ``delta2`` itself (eq 45), so it is used as ``delta2``.
    """
    I1, I2, I3, C, K, Tsf = (p[k] for k in ("I1", "I2", "I3", "C", "K", "Tsf"))
    wn = np.sqrt(K / I2)
    decay = np.exp(-C / (2.0 * I3) * tau)
    d2 = Tsf / K + V / wn * decay * np.sin(wn * tau)
    d1 = V * (np.exp(-C / I1 * tau) - decay * np.cos(wn * tau))
    return d2, d1


def _slips(run: Trajectory) -> list[tuple[Transition, Transition]]:
    """(start, end) transitions of each stick -> positive slip phase in a run."""
    trs = run.transitions
    return [(a, b) for a, b in zip(trs, trs[1:], strict=False)
            if a.source == "stick" and a.target == "slip_pos"]


@register("fig09_10_slip_approximations", 4,
          "Figs 9-10: approximate slip solutions (eqs 41, 46, 48)")
def fig09_10_slip_approximations(fig_path: Path) -> list[Check]:
    """The approximate analytical solutions of a positive slip (Sec. 6.2) against the exact
    numerical solution at 7 Hz, in the periodic steady state.

    I2/I1 = 0 (models/bilinear.yaml): eq (41) for delta1_dot from the stick -> slip jump
    V (eq 40) is exact with the exponent C/I1e of eq (38) (threshold 1e-9 of V); as
    printed, with C/I1, it is an approximation. I2/I1 = 0.005 (Fig 9) and 0.01 (Fig 10)
    (models/driveline.yaml): eqs (46) (delta2) and (48) (delta1_dot) from V =
    delta2_dot at the transition, on the first positive slip after the long pure-stick
    phase of the cycle (the transition the derivation assumes). The paper claims "good
    agreement" without a number; the threshold used is a maximum error of 10 % of the
    curve's scale over the slip (peak |delta1_dot|; the range of delta2), a difference
    that would show as a separate curve at the paper's plot scale. The worst slip of
    the cycle (small V, where the neglected excitation dominates) is reported.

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
    bil = model("bilinear").numeric({"f": F})
    pb = bil.parameter_values()
    orbit_b = pwsys.steady_state(bil)
    run_b = one_period(bil, orbit_b, dt=DT)
    i2d = bil.state_names.index("delta2_dot")
    a, b = _slips(run_b)[0]
    V = a.state_before[i2d]
    sel = (run_b.t > a.t) & (run_b.t < b.t)
    tau = run_b.t[sel] - a.t
    num = run_b["delta1_dot"][sel]
    exact41 = eq41(tau, a.t, V, pb)
    printed41 = eq41(tau, a.t, V, pb, exponent_inertia=pb["I1"])
    checks.append(at_most("I2/I1 = 0: eq 41 with exponent C/I1e (eq 38) vs numerical "
                          "delta1_dot, max error / V", float(np.max(np.abs(num - exact41)))
                          / abs(V), EXACT))
    checks.append(at_most("I2/I1 = 0: eq 41 as printed (exponent C/I1) vs numerical, max "
                          "error / peak delta1_dot", float(np.max(np.abs(num - printed41)))
                          / float(np.max(np.abs(num))), GOOD))
    bil_data = (run_b, tau, num, printed41, a.t)

    drive = model("driveline")
    data = {}
    for ratio in RATIOS:
        hm = drive.numeric({"f": F, "I2": f"{ratio}*I1"})
        p = hm.parameter_values()
        orbit = pwsys.steady_state(hm)
        run = one_period(hm, orbit, dt=DT)
        j2d = hm.state_names.index("delta2_dot")
        errs = []
        for k, (a, b) in enumerate(_slips(run)):
            V = a.state_before[j2d]
            sel = (run.t > a.t) & (run.t < b.t)
            tau = run.t[sel] - a.t
            d2, d1 = eq46_eq48(tau, V, p)
            n1, n2 = run["delta1_dot"][sel], run["delta2"][sel]
            e48 = float(np.max(np.abs(n1 - d1)) / np.max(np.abs(n1)))
            e46 = float(np.max(np.abs(n2 - d2)) / np.ptp(n2))
            errs.append((e48, e46, V))
            if k == 0:
                data[ratio] = (run, tau, n1, d1, n2, d2, a.t)
        fig = "Fig 9" if ratio == RATIOS[0] else "Fig 10"
        e48, e46, V = errs[0]
        checks.append(at_most(f"{fig}, I2/I1 = {ratio:g}: eq 48 vs numerical delta1_dot, "
                              f"first slip (V = {V:.3g} rad/s), max error / peak", e48, GOOD))
        checks.append(at_most(f"{fig}, I2/I1 = {ratio:g}: eq 46 vs numerical delta2, first "
                              "slip, max error / range of delta2", e46, GOOD))
        worst = max(errs, key=lambda e: e[0])
        checks.append(reported(f"{fig}, I2/I1 = {ratio:g}: worst of the cycle's "
                               f"{len(errs)} positive slips, eq 48 error / peak (at V = "
                               f"{worst[2]:.3g} rad/s)", worst[0], np.isfinite(worst[0]),
                               "finite"))
    _plot(fig_path, bil_data, data, pb)
    return checks


def _plot(fig_path: Path, bil_data: tuple, data: dict, pb: Mapping[str, float]) -> None:
    fig, axes = figure(2, 3, width=13.0, height=6.6)
    run_b, tau_b, num_b, approx_b, tc_b = bil_data
    sat = pb["Tsf"] / pb["K"]
    for row, ratio in enumerate(RATIOS):
        run, tau, n1, d1, n2, d2, tc = data[ratio]
        tag = "Fig 9" if row == 0 else "Fig 10"
        ax = axes[row][0]
        ax.plot(run_b.t, run_b["delta1_dot"], **LINES[0], label="I2/I1 = 0 (bilinear)")
        ax.plot(run.t, run["delta1_dot"], **LINES[1], label=f"I2/I1 = {ratio:g}")
        ax.set_xlabel("t (s), one period of the steady state")
        ax.set_ylabel("delta1_dot (rad/s)")
        ax.set_title(f"{tag}a: numerical solutions, {F:g} Hz")
        ax.legend()
        ax = axes[row][1]
        ax.plot(tau_b * 1e3, num_b, **LINES[0], label="numerical, I2/I1 = 0")
        ax.plot(tau_b[::40] * 1e3, approx_b[::40], "o", mfc="none", mec="k", ms=3.5,
                label="eq 41 as printed, I2/I1 = 0")
        ax.plot(tau * 1e3, n1, **LINES[1], label=f"numerical, I2/I1 = {ratio:g}")
        ax.plot(tau * 1e3, d1, **LINES[4], label="eq 48")
        ax.set_xlabel("time since the stick -> slip transition (ms)")
        ax.set_ylabel("delta1_dot (rad/s)")
        ax.set_title(f"{tag}b: first positive slip of the cycle")
        ax.legend()
        ax = axes[row][2]
        ax.plot(tau * 1e3, n2, **LINES[1], label=f"numerical, I2/I1 = {ratio:g}")
        ax.plot(tau * 1e3, d2, **LINES[4], label="eq 46 (as delta2)")
        ax.axhline(sat, color="k", lw=0.8, label="Tsf/K (bilinear: held)")
        ax.set_xlabel("time since the stick -> slip transition (ms)")
        ax.set_ylabel("delta2 (rad)")
        ax.set_title(f"{tag}b: delta2 in the same slip")
        ax.legend(loc="lower right")
    save(fig, fig_path, "Figs 9-10: approximate analytical slip solutions vs the numerical "
                        "solution")
