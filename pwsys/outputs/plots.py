"""Frequency-response and boundary plots in the style of Duan & Singh (2006), Figs 5 and 13."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

import matplotlib as mpl
import numpy as np
from matplotlib.figure import Figure

from .export import atomic_open, with_unit

if TYPE_CHECKING:  # results are drawn, never computed here
    from ..analysis.boundaries import BoundaryResult
    from ..analysis.continuation import ContinuationResult
    from ..analysis.regimes import RegimeMap
    from ..analysis.sweep import SweepResult
    from ..analysis.tracking import TrackResult

_STYLES = ["o", "--", "x", "-.", "-", ":", "s", "^"]


def _label(fixed: dict, key: str | None) -> str:
    if key is None:
        return ""
    return f"{key} = {fixed.get(key)}"


def plot_sweep(results: Sequence[SweepResult], outputs: Sequence[str], path: str, *,
               vary: str | None = None, regimes: Sequence[BoundaryResult] = (),
               rms: bool = True) -> None:
    """Max and min (and rms) of ``outputs`` against the swept parameter.

    One curve per result (a ``--vary`` family); the linear-theory stick–slip
    regimes of ``regimes`` are shaded; points that did not converge are marked.
    """
    rows = len(outputs)
    cols = 2 if rms else 1
    # A Figure of its own (no pyplot): no backend is chosen and no global state touched.
    fig = Figure(figsize=(6.5 * cols, 3.6 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    colors = mpl.rcParams["axes.prop_cycle"].by_key()["color"]
    for r, out in enumerate(outputs):
        ax = axes[r][0]
        for k, res in enumerate(results):
            v = res.values
            style = _STYLES[k % len(_STYLES)]
            color = colors[k % len(colors)]
            marker = style if style in "ox s^" else None
            ls = "none" if marker else style
            lab = _label(res.fixed, vary) or None
            bad = np.array([not p.converged for p in res.points])
            weak = np.array([p.converged and p.stable is False for p in res.points])
            y_max, y_min, y_rms = (res.metric(out, s) for s in ("max", "min", "rms"))
            for y in (y_max, y_min, y_rms):
                y[bad] = np.nan  # no orbit: no data
            ax.plot(v, y_max, linestyle=ls, marker=marker, color=color, markersize=4,
                    label=lab)
            ax.plot(v, y_min, linestyle=ls, marker=marker, color=color, markersize=4)
            hollow = [(ax, y_max), (ax, y_min)] + ([(axes[r][1], y_rms)] if rms else [])
            for j, (where, y) in enumerate(hollow if weak.any() else []):
                where.plot(v[weak], y[weak], "o", mfc="white", mec=color, markersize=5,
                           label="unstable orbit" if k == 0 and j == 0 else None)
            if bad.any():
                ax.plot(v[bad], np.zeros(bad.sum()), "x", color="tab:red", markersize=6,
                        transform=ax.get_xaxis_transform(), clip_on=False,
                        label="no periodic orbit" if k == 0 else None)
            if rms:
                axes[r][1].plot(v, y_rms, linestyle=ls, marker=marker, color=color,
                                markersize=4, label=lab)
        for k, reg in enumerate(regimes):
            for lo, hi in reg.intervals:
                for c in range(cols):
                    axes[r][c].axvspan(lo, hi, color=colors[k % len(colors)], alpha=0.08,
                                       lw=0)
                    for edge in (lo, hi):
                        axes[r][c].axvline(edge, color=colors[k % len(colors)], lw=0.6,
                                           ls=":")
        units = results[0].units
        ax.set_ylabel(f"{with_unit(out, units)}: max / min")
        ax.grid(alpha=0.3)
        if rms:
            axes[r][1].set_ylabel(f"{with_unit(out, units)}: rms")
            axes[r][1].grid(alpha=0.3)
    for c in range(cols):
        axes[-1][c].set_xlabel(with_unit(results[0].parameter, results[0].units))
    title = f"{results[0].model}: steady-state response"
    if regimes:
        title += " (shaded: stick–slip by linear theory)"
    fig.suptitle(title)
    if len(results) > 1 or any(not p.converged or p.stable is False
                               for res in results for p in res.points):
        axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)


def plot_boundaries(results: Sequence[BoundaryResult], path: str, *,
                    vary: str | None = None) -> None:
    """Stick–slip regimes against the parameter, one row per family member (Fig 5)."""
    fig = Figure(figsize=(7, 0.6 + 0.55 * len(results)))
    ax = fig.subplots()
    for k, res in enumerate(results):
        for lo, hi in res.intervals:
            ax.barh(k, hi - lo, left=lo, height=0.5, color="tab:red", alpha=0.6)
        for lo, hi in res.locked_intervals:
            ax.barh(k, hi - lo, left=lo, height=0.5, color="tab:green", alpha=0.35)
    ax.set_yticks(range(len(results)))
    ax.set_yticklabels([_label(r.fixed, vary) or r.model for r in results])
    ax.set_xlabel(with_unit(results[0].parameter, results[0].units))
    ax.set_title(f"{results[0].model}: stick–slip (red) and pure {results[0].mode} (green), "
                 "linear theory", fontsize=10)
    ax.set_xlim(*results[0].range)
    fig.tight_layout()
    _save(fig, path)


_MARKS = {"fold": ("o", "fold"), "period_doubling": ("s", "period doubling"),
          "torus": ("D", "torus"), "grazing": ("^", "grazing"),
          "vanishing_segment": ("v", "vanishing segment")}


def plot_branches(result: ContinuationResult, outputs: Sequence[str], path: str) -> None:
    """Bifurcation diagram: the max of each output over the orbit against the parameter,
    stable parts solid, unstable dashed, every special point marked and labelled."""
    fig = Figure(figsize=(6.5, 3.4 * len(outputs)))
    axes = fig.subplots(len(outputs), 1, squeeze=False)[:, 0]
    units = result.units
    par = result.parameter
    for ax, out in zip(axes, outputs, strict=True):
        for b in result.branches:
            v = np.array([p.value for p in b.points])
            y = np.array([p.outputs.get(out, {}).get("max", np.nan) for p in b.points])
            stable = np.array([p.stable is True for p in b.points])
            # Each run of equal stability as one line, joined to the next point.
            start = 0
            for k in range(1, len(v) + 1):
                if k == len(v) or stable[k] != stable[start]:
                    hi = min(k + 1, len(v))
                    ax.plot(v[start:hi], y[start:hi], color="black", lw=1.2,
                            ls="-" if stable[start] else "--")
                    start = k
        for sp in result.special_points:
            y_sp = sp.outputs.get(out, {}).get("max", np.nan)
            marker, label = _MARKS.get(sp.type, ("x", sp.type))
            ax.plot([sp.value], [y_sp], marker, mfc="white", mec="tab:red", ms=7, mew=1.4)
            ax.annotate(label, (sp.value, y_sp), textcoords="offset points", xytext=(5, 5),
                        fontsize=8, color="tab:red")
        ax.set_ylabel(f"max {with_unit(out, units)}")
        ax.tick_params(direction="in", top=True, right=True)
        ax.grid(alpha=0.25)
    axes[-1].set_xlabel(with_unit(par, units))
    axes[0].set_title(f"{result.model}: periodic orbits (solid stable, dashed unstable)",
                      fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def plot_curves(result: TrackResult, path: str) -> None:
    """Special-point curves in the plane of the two parameters."""
    fig = Figure(figsize=(6.0, 4.2))
    ax = fig.subplots()
    styles = ["-", "--", "-.", ":"]
    for k, c in enumerate(result.curves):
        label = f"{c.type}" + (f" ({c.detail})" if c.detail else "")
        ax.plot([p.value for p in c.points], c.q, styles[k % len(styles)], color="black",
                marker=".", ms=3, lw=1.1, label=label)
    ax.set_xlabel(with_unit(result.parameter, result.units))
    ax.set_ylabel(with_unit(result.parameter2, result.units))
    ax.tick_params(direction="in", top=True, right=True)
    ax.grid(alpha=0.25)
    if result.curves:
        ax.legend(fontsize=8)
    ax.set_title(f"{result.model}: {result.type} curves", fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def plot_regimes(result: RegimeMap, path: str, curves: Sequence[TrackResult] = ()) -> None:
    """The regime map: each class of steady state a colour (points without a periodic
    orbit grey, failed ones white), special-point curves drawn over it."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    fig = Figure(figsize=(7.5, 4.8))
    ax = fig.subplots()
    palette = mpl.colormaps["tab20"].colors
    colours = []
    k = 0
    for r in result.regimes:
        if r.label == "not periodic":
            colours.append((0.55, 0.55, 0.55))
        elif r.label == "failed":
            colours.append((1.0, 1.0, 1.0))
        else:
            colours.append(palette[(2 * k) % 20 if k < 10 else (2 * k + 1) % 20])
            k += 1
    cmap = ListedColormap(colours or [(1, 1, 1)])
    v, q = np.asarray(result.values), np.asarray(result.values2)
    ax.pcolormesh(v, q, result.grid, cmap=cmap, vmin=-0.5, vmax=len(colours) - 0.5,
                  shading="nearest", rasterized=True)
    styles = ["-", "--", "-.", ":"]
    for j, tr in enumerate(curves):
        for c in tr.curves:
            ax.plot([p.value for p in c.points], c.q, styles[j % len(styles)], color="black",
                    lw=1.2)
    handles = [Patch(facecolor=colours[r.id], edgecolor="0.3", label=r.label)
               for r in result.regimes]
    handles += [mpl.lines.Line2D([], [], color="black", ls=styles[j % len(styles)],
                                 label=f"{tr.type} curves") for j, tr in enumerate(curves)]
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0),
              frameon=False)
    ax.set_xlabel(with_unit(result.parameter, result.units))
    ax.set_ylabel(with_unit(result.parameter2, result.units))
    ax.tick_params(direction="in", top=True, right=True)
    ax.set_title(f"{result.model}: steady-state regimes", fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def _save(fig: Figure, path: str) -> None:
    fmt = os.path.splitext(path)[1].lstrip(".").lower() or "png"
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, dpi=120, format=fmt)
