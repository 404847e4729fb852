"""Frequency-response and boundary plots in the style of Duan & Singh (2006), Figs 5 and 13."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.transforms import Bbox

from .export import atomic_open, with_unit
from .style import DPI, SHADE, figure, line, styled

if TYPE_CHECKING:  # results are drawn, never computed here
    from ..analysis.boundaries import BoundaryResult
    from ..analysis.continuation import ContinuationResult
    from ..analysis.regimes import RegimeMap
    from ..analysis.sweep import SweepResult
    from ..analysis.tracking import TrackResult



def _label(fixed: dict, key: str | None) -> str:
    if key is None:
        return ""
    value = fixed.get(key)
    return f"{key} = {value:g}" if isinstance(value, float) else f"{key} = {value}"


def plot_sweep(results: Sequence[SweepResult], outputs: Sequence[str], path: str, *,
               vary: str | None = None, regimes: Sequence[BoundaryResult] = (),
               rms: bool = True) -> None:
    """Max and min (and rms) of ``outputs`` against the swept parameter (Fig 13 style).

    One line style per result (a ``--vary`` family); unstable orbits as hollow circles;
    points without a periodic orbit have no data, only a tick on the axis; the
    linear-theory regimes where the locked mode is left are shaded for a single curve
    and drawn as edges, in the curve's line style, for a family.
    """
    with styled():
        rows, cols = len(outputs), 2 if rms else 1
        fig, axes = figure(rows, cols, width=5.2 * cols, height=2.8 * rows + 0.4)
        units = results[0].units
        for r, out in enumerate(outputs):
            panels = [axes[r][c] for c in range(cols)]
            for k, res in enumerate(results):
                _sweep_curves(panels, res, out, k, _label(res.fixed, vary) or None, rms)
            for k, reg in enumerate(regimes):
                for ax in panels:
                    _regime(ax, reg, k, len(regimes))
            axes[r][0].set_ylabel(f"{with_unit(out, units)}: max and min")
            if rms:
                axes[r][1].set_ylabel(f"{with_unit(out, units)}: rms")
        for c in range(cols):
            axes[-1][c].set_xlabel(with_unit(results[0].parameter, units))
        title = f"{results[0].model}: steady-state response"
        if len(regimes) == 1:
            title += f" (shaded: the linear response leaves {regimes[0].mode})"
        elif regimes:
            title += (f" (thin lines, in each curve's style: where the linear response "
                      f"leaves {regimes[0].mode})")
        fig.suptitle(title)
        if len(results) > 1 or any(not p.converged or p.stable is False
                                   for res in results for p in res.points):
            axes[0][0].legend()
        fig.tight_layout()
        _save(fig, path)


def _sweep_curves(panels: list, res: SweepResult, out: str, k: int, label: str | None,
                  rms: bool) -> None:
    v = res.values
    style = line(k)
    bad = np.array([not p.converged for p in res.points])
    weak = np.array([p.converged and p.stable is False for p in res.points])
    series = [res.metric(out, "max"), res.metric(out, "min")]
    if rms:
        series.append(res.metric(out, "rms"))
    for y in series:
        y[bad] = np.nan  # no orbit: no data
    places = [panels[0], panels[0]] + ([panels[1]] if rms else [])
    for j, (ax, y) in enumerate(zip(places, series, strict=True)):
        ax.plot(v, y, **style, label=label if j == 0 else None)
        if weak.any():
            ax.plot(v[weak], y[weak], "o", mfc="white", mec=style["color"],
                    label="unstable orbit" if k == 0 and j == 0 else None)
    if bad.any():
        for ax in panels:
            ax.plot(v[bad], np.zeros(bad.sum()), "|", color="0.4", markersize=8,
                    transform=ax.get_xaxis_transform(), clip_on=False,
                    label="no periodic orbit" if k == 0 and ax is panels[0] else None)


def _regime(ax: Any, reg: BoundaryResult, k: int, count: int) -> None:
    """A linear-theory regime on an axis: shaded alone, edges in a family."""
    for lo, hi in reg.intervals:
        if count == 1:
            ax.axvspan(lo, hi, color=SHADE, lw=0, zorder=0)
        else:
            for edge in (lo, hi):
                ax.axvline(edge, **{**line(k), "lw": 0.7}, zorder=0)


def plot_boundaries(results: Sequence[BoundaryResult], path: str, *,
                    vary: str | None = None) -> None:
    """Where the linear response leaves the locked mode (grey) against the parameter,
    one row per family member (Fig 5 style)."""
    with styled():
        fig, axes = figure(1, 1, width=6.5, height=0.9 + 0.45 * len(results))
        ax = axes[0][0]
        for k, res in enumerate(results):
            for lo, hi in res.intervals:
                ax.barh(k, hi - lo, left=lo, height=0.5, color="0.35")
            for lo, hi in res.locked_intervals:
                ax.barh(k, hi - lo, left=lo, height=0.5, color="white", edgecolor="0.35",
                        lw=0.6)
        ax.set_yticks(range(len(results)))
        ax.set_yticklabels([_label(r.fixed, vary) or r.model for r in results])
        ax.set_xlabel(with_unit(results[0].parameter, results[0].units))
        mode = results[0].mode
        ax.set_title(f"{results[0].model} by linear theory: grey where the response "
                     f"leaves {mode}", loc="left")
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
        kinds: dict[str, str] = {}
        for sp in result.special_points:
            y_sp = sp.outputs.get(out, {}).get("max", np.nan)
            marker, label = _MARKS.get(sp.type, ("x", sp.type))
            ax.plot([sp.value], [y_sp], marker, mfc="white", mec="tab:red", ms=7, mew=1.4)
            kinds.setdefault(label, marker)
        lo, hi = ax.get_ylim()
        if hi - lo <= 1e-6 * max(abs(lo), abs(hi)):
            # (every orbit's max at one value, as an impacting orbit's at its stop: a
            # range of rounding would be drawn as if it were the response's)
            mid = 0.5 * (lo + hi)
            ax.set_ylim(mid - 0.05 * abs(mid), mid + 0.05 * abs(mid))
        ax.ticklabel_format(axis="y", useOffset=False)
        _label_points(fig, ax, result.special_points, out)
        for label, marker in kinds.items():  # (the legend names every marker's kind)
            ax.plot([], [], marker, mfc="white", mec="tab:red", ms=7, mew=1.4, label=label)
        if kinds:
            ax.legend(fontsize=8, loc="best", framealpha=0.9)
        ax.set_ylabel(f"max {with_unit(out, units)}")
        ax.tick_params(direction="in", top=True, right=True)
        ax.grid(alpha=0.25)
    axes[-1].set_xlabel(with_unit(par, units))
    axes[0].set_title(f"{result.model}: periodic orbits (solid stable, dashed unstable)",
                      fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def _label_points(fig: Figure, ax: Any, points: Sequence[Any], out: str) -> None:
    """Name each special point beside its marker where the text keeps clear of the
    names already placed (special points crowd where branches meet: the legend names
    the markers left without text)."""
    renderer = FigureCanvasAgg(fig).get_renderer()  # (text extents, before saving)
    ax.autoscale_view()  # (the axes' limits, as the data set them)
    shown = [(sp, sp.outputs.get(out, {}).get("max", np.nan)) for sp in points]
    shown = sorted(((sp, y) for sp, y in shown if np.isfinite(y)), key=lambda s: s[0].value)
    r = 0.6 * renderer.points_to_pixels(7.0)  # (half a marker, and a little)
    marks = [Bbox.from_bounds(x - r, y - r, 2 * r, 2 * r) for x, y in
             (ax.transData.transform((sp.value, y)) for sp, y in shown)]
    placed: list[Any] = []
    for k, (sp, y) in enumerate(shown):
        label = _MARKS.get(sp.type, ("x", sp.type))[1]
        text = ax.annotate(label, (sp.value, y), textcoords="offset points", xytext=(5, 5),
                           fontsize=8, color="tab:red")
        box = text.get_window_extent(renderer).expanded(1.1, 1.3)
        if any(box.overlaps(q) for q in placed) or \
                any(box.overlaps(m) for j, m in enumerate(marks) if j != k):
            text.remove()
        else:
            placed.append(box)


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
        fig.savefig(fh, dpi=DPI, format=fmt)
