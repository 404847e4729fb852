"""Shared pieces of the validation cases: models, closed forms, figure style.

The closed forms here are written from the paper's equations (Duan & Singh,
J. Sound Vib. 289 (2006) 657-688) by hand, independently of pwsys: they are
the references the cases compare the engine against.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from scipy.linalg import expm

import pwsys
from pwsys import BoundaryResult, CompiledModel, NumericModel, PeriodicOrbit, Segment, Trajectory
from pwsys.outputs import style
from pwsys.outputs.style import LINES, MARKERS  # noqa: F401 - the cases take them from here

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
OWN_MODELS = Path(__file__).resolve().parent / "models"


# -------------------------------------------------------------------- models
def model_path(name: str) -> Path:
    """``models/<name>.yaml``, or ``validation/models/<name>.yaml`` for the suite's own."""
    for folder in (MODELS, OWN_MODELS):
        path = folder / f"{name}.yaml"
        if path.exists():
            return path
    raise FileNotFoundError(f"no model file {name}.yaml in {MODELS} or {OWN_MODELS}")


@cache
def model(name: str) -> CompiledModel:
    """The compiled model ``name`` (loaded once per process)."""
    return pwsys.load(model_path(name))


def one_period(hm: NumericModel, orbit: PeriodicOrbit, periods: int = 1,
               dt: float | None = None, samples: int = 2001) -> Trajectory:
    """Exact samples of whole forcing periods of an orbit, re-simulated from its point.

    Parameters
    ----------
    hm : NumericModel
        The model the orbit belongs to (one parameter set, ``CompiledModel.numeric``).
    orbit : PeriodicOrbit
        A converged orbit (its ``t0``, ``x0``, ``mode0`` start the run).
    periods : int
        Forcing periods to simulate.
    dt : float, optional
        Uniform sample step; default ``samples`` points over the span.
    samples : int
        Number of samples when ``dt`` is not given.

    Returns
    -------
    Trajectory
        The completed run.

    Raises
    ------
    RuntimeError
        If the run stops early.
    """
    T = orbit.forcing_period * periods
    if dt is not None:
        t = orbit.t0 + np.arange(0.0, T + 0.5 * dt, dt)
        t = t[t <= orbit.t0 + T]
    else:
        t = orbit.t0 + np.linspace(0.0, T, samples)
    run = pwsys.simulate(hm, float(t[-1]), t0=orbit.t0, x0=orbit.x0, mode=orbit.mode0,
                         t_out=t)
    if not run.completed:
        raise RuntimeError(f"re-simulation of the orbit stopped: {run.message}")
    return run


def slips_per_period(orbit: PeriodicOrbit) -> float:
    """Entries into positive or negative slip per forcing period."""
    return orbit.entries_per_period("slip_pos") + orbit.entries_per_period("slip_neg")


def half_range(orbit_or_stats: Any, name: str) -> float:
    """``(max - min) / 2`` of an output of an orbit: the amplitude of a harmonic response."""
    s = orbit_or_stats.outputs[name]
    return 0.5 * (s.max - s.min)


def edges_of(res: BoundaryResult) -> list[float]:
    """The stick-slip edges of a boundary scan strictly inside its range."""
    lo, hi = res.range
    return [e for iv in res.intervals for e in iv if lo < e < hi]


def width_of(res: BoundaryResult) -> float:
    """Total width of the stick-slip intervals of a boundary scan."""
    return float(sum(b - a for a, b in res.intervals))


# ------------------------------------------- closed forms: driveline, eq 8-10
def stick_constants(p: Mapping[str, float]) -> dict[str, float]:
    """Constants of the pure-stick equation (8) and its steady state, eq (9).

    Parameters
    ----------
    p : mapping
        Driveline parameters (``I1, I2, I3, C, K, Tm, Tp, f``).

    Returns
    -------
    dict
        ``Ieq``, ``Teq``, the eq (9) amplitude ``amp`` and phase lag ``psi``, the
        excitation ``w = 2 pi f`` and the mean ``Tm/K``.
    """
    I1, I2, I3, C, K = p["I1"], p["I2"], p["I3"], p["C"], p["K"]
    w = 2.0 * np.pi * p["f"]
    Ieq = I3 * (I1 + I2) / (I1 + I2 + I3)
    Teq = p["Tp"] * I3 / (I1 + I2 + I3)
    amp = Teq / np.sqrt((K - Ieq * w**2) ** 2 + (C * w) ** 2)
    psi = float(np.arctan2(C * w, K - Ieq * w**2))
    return {"Ieq": Ieq, "Teq": Teq, "amp": float(amp), "psi": psi, "w": w,
            "mean": p["Tm"] / K}


def eq28_solution(p: Mapping[str, float], t: np.ndarray, d0: float, v0: float,
                  td: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``delta2`` and its rate in pure stick from ``delta2(td) = d0``, ``delta2'(td) = v0``.

    Eq (28): ``exp(-gamma s) (B11 cos ws s + B12 sin ws s) + Tm/K + A sin(w t - psi)``
    with ``s = t - td``, ``gamma = C / (2 I_eq)``, ``ws = sqrt(K / I_eq - gamma^2)``;
    the particular part is eq (9)-(10) in absolute time (the excitation is
    ``Tp sin(w t)``), ``B11, B12`` follow from the initial values.

    Parameters
    ----------
    p : mapping
        Driveline parameters.
    t : ndarray
        Times (s), absolute.
    d0, v0 : float
        ``delta2`` and ``delta2_dot`` at ``td``.
    td : float
        Start of the stick phase (s).

    Returns
    -------
    delta2, delta2_dot : ndarray
    """
    c = stick_constants(p)
    A, psi, w, Ieq = c["amp"], c["psi"], c["w"], c["Ieq"]
    gamma = p["C"] / (2.0 * Ieq)
    ws = np.sqrt(p["K"] / Ieq - gamma**2)
    B11 = d0 - c["mean"] - A * np.sin(w * td - psi)
    B12 = (v0 - A * w * np.cos(w * td - psi) + gamma * B11) / ws
    s = np.asarray(t, dtype=float) - td
    decay = np.exp(-gamma * s)
    cs, sn = np.cos(ws * s), np.sin(ws * s)
    delta = c["mean"] + A * np.sin(w * t - psi) + decay * (B11 * cs + B12 * sn)
    rate = A * w * np.cos(w * t - psi) + decay * ((ws * B12 - gamma * B11) * cs
                                                  - (ws * B11 + gamma * B12) * sn)
    return delta, rate


def eq29_gamma(p: Mapping[str, float], t: np.ndarray, delta2: np.ndarray,
               delta2_dot: np.ndarray) -> np.ndarray:
    """The torque the clutch must carry to stick, eq (29).

    Parameters
    ----------
    p : mapping
        Driveline parameters.
    t, delta2, delta2_dot : ndarray
        Times and the spring's angle and rate there.

    Returns
    -------
    ndarray
        ``Gamma(t)`` (N m).
    """
    I1, I2 = p["I1"], p["I2"]
    Te = p["Tm"] + p["Tp"] * np.sin(2.0 * np.pi * p["f"] * np.asarray(t))
    return (I2 / (I1 + I2) * (Te - p["C"] * delta2_dot) + I1 / (I1 + I2) * p["K"] * delta2)


# ------------------------------------------------------- exact energy balance
def _signal_index(hm: NumericModel, name: str) -> int:
    """Column of output ``name`` in :meth:`NumericModel.signals` (states come first)."""
    return hm.n + hm.output_names.index(name)


def segment_work(hm: NumericModel, seg: Segment, nodes: int = 24) -> float:
    """``int (power_in - power_loss) dt`` over one flow segment, exactly.

    A ``Segment(t0, t1, mode, z0)`` is the exact flow ``z(t) = expm(M (t - t0)) z0``;
    it is cut into pieces of at most one radian of the mode's fastest eigenvalue and
    integrated with ``nodes``-point Gauss-Legendre (exact to rounding for these
    smooth pieces). Rows of ``Z`` are augmented states ``[x, generator]``; the
    generator part is set from ``hm.generator(t)``.

    Parameters
    ----------
    hm : NumericModel
        A model (one parameter set) with outputs ``power_in`` and ``power_loss``.
    seg : Segment
        One piece of a run's exact flow (``run.segments``).
    nodes : int
        Gauss-Legendre nodes per piece.

    Returns
    -------
    float
        The work over ``[seg.t0, seg.t1]``.
    """
    x, wts = np.polynomial.legendre.leggauss(nodes)
    i_in = _signal_index(hm, "power_in")
    i_loss = _signal_index(hm, "power_loss")
    M = hm.M[0, seg.mode]
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))
    pieces = max(1, int(np.ceil((seg.t1 - seg.t0) * rho)))
    edges = np.linspace(seg.t0, seg.t1, pieces + 1)
    total = 0.0
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        s = a + (b - a) * (x + 1.0) / 2.0
        Z = np.array([expm(M * (si - seg.t0)) @ seg.z0 for si in s])
        Z[:, hm.n:] = hm.generator(s)  # (len(s), generator size)
        Y = hm.signals(seg.mode, Z)
        total += (b - a) / 2.0 * float(wts @ (Y[:, i_in] - Y[:, i_loss]))
    return total


def segment_end_output(hm: NumericModel, seg: Segment, name: str) -> float:
    """The output ``name`` at the end ``t1`` of a segment, on the exact flow."""
    z = expm(hm.M[0, seg.mode] * (seg.t1 - seg.t0)) @ seg.z0
    z[hm.n:] = hm.generator(seg.t1)
    return float(hm.signals(seg.mode, z[None, :])[0, _signal_index(hm, name)])


def exact_work(hm: NumericModel, run: Trajectory) -> float:
    """``int (power_in - power_loss) dt`` over a whole run, segment by segment."""
    return float(sum(segment_work(hm, seg) for seg in run.segments))


# --------------------------------------------------------------- figure style
# The package's one figure style (the command line's plots use it too): the paper's
# black-and-white line styles; markers for discrete points (o discontinuous model, x
# pure-stick solution).


def figure(rows: int, cols: int, width: float = 10.0, height: float | None = None
           ) -> tuple[Figure, np.ndarray]:
    """A figure with a ``rows x cols`` grid of axes in the suite's (paper-like) style.

    The figure is a plain :class:`matplotlib.figure.Figure`, not one of pyplot's:
    it needs no display and no backend choice (``savefig`` renders with Agg), and
    it leaves pyplot's figures and backend alone.

    Parameters
    ----------
    rows, cols : int
        The grid.
    width, height : float
        Size in inches (default height: 2.9 per row).

    Returns
    -------
    fig, axes
        The figure and a 2-d array of axes.
    """
    matplotlib.rcParams.update(style.RC)  # the suite runs each case inside an rc_context
    return style.figure(rows, cols, width, height)


def shade(ax: Axes, intervals: Sequence[Sequence[float]], color: str = style.SHADE,
          label: str | None = None) -> None:
    """Shade stick-slip intervals (linear theory) on a frequency axis."""
    for k, (lo, hi) in enumerate(intervals):
        ax.axvspan(lo, hi, color=color, lw=0, zorder=0, label=label if k == 0 else None)


def save(fig: Figure, path: Path, title: str | None = None) -> None:
    """Write the figure as PNG."""
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=style.DPI, format="png")
