"""Case 1 -- Fig 5: stick-slip boundaries by linear theory, confirmed by the nonlinear model."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import pwsys
from pwsys import CompiledModel

from ..common import LINES, edges_of, figure, model, save, width_of
from ..registry import Check, equal, monotone, register

F_LO, F_HI = 0.5, 40.0          # the frequency range scanned (Hz)
FAMILIES = {                    # the discrete curves of Fig 5 a/b/c
    "I2": (0.002, 0.02, 0.04, 0.08),
    "Tsf": (250.0, 350.0, 450.0, 550.0),
    "Tp": (150.0, 250.0, 350.0),
}
DENSE = {                       # parameter grids for the boundary curves of the figure
    "I2": np.linspace(0.002, 0.08, 14),
    "Tsf": np.linspace(200.0, 600.0, 15),
    "Tp": np.linspace(100.0, 400.0, 13),
}
SIDES = (0.01, 0.001)           # relative offsets from every edge for the nonlinear check
UNITS = {"I2": "kg m^2", "Tsf": "N m", "Tp": "N m"}


@register("fig05_boundaries", 1, "Fig 5: stick-slip boundaries vs I2, Tsf, Tp")
def fig05_boundaries(fig_path: Path) -> list[Check]:
    """Linear-theory stick-slip boundaries (Sec. 4, eq 13) against Fig 5's trends and the
    nonlinear steady states.

    For each curve of Fig 5 a/b/c (I2 = 0.002-0.08, Tsf = 250-550, Tp = 150-350) the
    frequency intervals where the locked (stick) mode's exact harmonic response would
    reach |Gamma| = Tsf are computed by ``boundaries`` on 0.5-40 Hz. Checked against
    the paper's stated trends (the upper threshold drops as I2 grows; the stick-slip
    regime narrows as Tsf grows and widens as Tp grows; no numbers are given) and,
    tolerance-free, against the nonlinear model: at 1 % and 0.1 % on both sides of
    every edge the periodic steady state (shooting from the default initial state)
    has transitions exactly where linear theory says stick-slip.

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
    family_res = {k: [pwsys.boundaries(drive, "f", F_LO, F_HI, params={k: v}, num=200)
                      for v in vals] for k, vals in FAMILIES.items()}

    uppers = [res.intervals[-1][1] if res.intervals else np.nan for res in family_res["I2"]]
    checks.append(monotone("Fig 5a: upper stick-slip edge (Hz) vs I2 = 0.002, 0.02, 0.04, "
                           "0.08", uppers, "decreasing", strict=True))
    checks.append(monotone("Fig 5b: stick-slip width (Hz) vs Tsf = 250, 350, 450, 550",
                           [width_of(r) for r in family_res["Tsf"]], "decreasing",
                           strict=True))
    checks.append(monotone("Fig 5c: stick-slip width (Hz) vs Tp = 150, 250, 350",
                           [width_of(r) for r in family_res["Tp"]], "increasing", strict=True))

    # Nonlinear steady states on both sides of every edge.
    points: dict[str, list[tuple[float, float, bool]]] = {k: [] for k in FAMILIES}
    mismatches, unconverged, total = [], 0, 0
    for key, vals in FAMILIES.items():
        for v, res in zip(vals, family_res[key], strict=True):
            for e in edges_of(res):
                for rel in SIDES:
                    for f in (e * (1 - rel), e * (1 + rel)):
                        orbit = pwsys.steady_state(drive, params={key: v, "f": f})
                        total += 1
                        if not orbit.converged:
                            unconverged += 1
                        slips = orbit.transitions_per_period > 0
                        if rel == SIDES[0]:
                            points[key].append((v, f, slips))
                        if slips != res.contains(f) or not orbit.converged:
                            mismatches.append(f"{key}={v:g}, f={f:.4f}")
    checks.append(equal(f"steady states at +-1% and +-0.1% of every edge ({total} orbits) "
                        "not converged", unconverged, 0))
    checks.append(Check(f"steady states whose stick/slip disagrees with linear theory "
                        f"(of {total} at +-1% and +-0.1% of every edge)", "= 0",
                        str(len(mismatches)) + (f" ({'; '.join(mismatches[:3])})"
                                                if mismatches else ""),
                        not mismatches))

    _plot(fig_path, drive, points)
    return checks


def _plot(fig_path: Path, drive: CompiledModel, points: dict[str, list[tuple[float, float, bool]]]
          ) -> None:
    fig, axes = figure(1, 3, width=12.0, height=3.8)
    for ax, (key, grid), tag in zip(axes[0], DENSE.items(), "abc", strict=True):
        lower, upper = [], []
        for v in grid:
            res = pwsys.boundaries(drive, "f", 0.2, 45.0, params={key: float(v)}, num=120)
            iv = res.intervals
            # An interval starting at the scan's lower end has no lower edge: slip down to 0.
            lower.append(iv[0][0] if iv and iv[0][0] > res.range[0] else np.nan)
            upper.append(iv[-1][1] if iv else np.nan)
        lower, upper = np.array(lower), np.array(upper)
        ax.fill_between(grid, np.nan_to_num(lower, nan=0.0), upper, color="0.88", lw=0,
                        label="stick-slip (linear)")
        ax.plot(grid, upper, **LINES[0], label="upper boundary")
        ax.plot(grid, lower, **LINES[1], label="lower boundary")
        pts = points[key]
        stick = [(v, f) for v, f, s in pts if not s]
        slip = [(v, f) for v, f, s in pts if s]
        if stick:
            ax.plot(*zip(*stick, strict=True), "o", mfc="none", mec="k", ms=5,
                    label="nonlinear: pure stick")
        if slip:
            ax.plot(*zip(*slip, strict=True), "x", color="k", ms=5,
                    label="nonlinear: stick-slip")
        ax.set_xlabel(f"{key} ({UNITS[key]})")
        ax.set_ylabel("excitation frequency f (Hz)")
        ax.set_ylim(0, 25)
        ax.set_title(f"({tag}) variation with {key}")
        if tag == "a":
            ax.legend(loc="upper right")
    save(fig, fig_path, "Fig 5: stick-slip boundaries by linear theory (Sec. 4), "
                        "nonlinear steady states at +-1% of each edge")
