"""One figure style for the command line's plots and the validation suite's: the
paper's black-and-white line styles, inward ticks on all four sides, small type,
light grey shading, 200 dpi. Nothing here changes matplotlib's global state: a
figure is made and saved inside :func:`styled`."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.figure import Figure

# Solid, dashed, dotted, dash-dot, then grey: one per curve of a family.
LINES: list[dict[str, Any]] = [
    {"color": "k", "ls": "-", "lw": 1.1},
    {"color": "k", "ls": "--", "lw": 1.1},
    {"color": "k", "ls": ":", "lw": 1.4},
    {"color": "k", "ls": "-.", "lw": 1.1},
    {"color": "0.5", "ls": "-", "lw": 1.6},
    {"color": "0.5", "ls": "--", "lw": 1.4},
]
MARKERS: list[str] = ["o", "x", "D", "s", "^", "v"]
SHADE = "0.88"  # linear-theory regimes
DPI = 200
RC = {"font.size": 8.5, "axes.titlesize": 9, "legend.fontsize": 7.5, "axes.grid": False,
      "legend.frameon": False, "lines.markersize": 3.5}


@contextlib.contextmanager
def styled() -> Iterator[None]:
    """The style's matplotlib settings for the figures made (and saved) inside."""
    with mpl.rc_context(RC):
        yield


def figure(rows: int, cols: int, width: float = 10.0, height: float | None = None
           ) -> tuple[Figure, np.ndarray]:
    """A figure with a ``rows x cols`` grid of axes in the style (call it inside
    :func:`styled`, which the sizes of its text are taken from).

    The figure is a plain :class:`matplotlib.figure.Figure`, not one of pyplot's: it
    needs no display and no backend choice, and leaves pyplot's state alone.
    """
    fig = Figure(figsize=(width, height if height is not None else 2.9 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.flat:
        ax.tick_params(direction="in", top=True, right=True)
    return fig, axes


def line(k: int) -> dict[str, Any]:
    """The line style of curve ``k`` of a family."""
    return LINES[k % len(LINES)]
