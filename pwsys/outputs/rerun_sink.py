"""Stream runs to a rerun recording: every transition, every state, output and input.

The engine never imports rerun; this module is an :class:`~pwsys.core.engine.Observer`
that turns what the engine reports into rerun data, logged in bulk (``send_columns``),
on these timelines and entities (``P`` is the optional ``entity_prefix``):

================================  =========================================================
``P/states/<name>``               ``Scalars`` per state, on ``sim_time``
``P/outputs/<name>``              ``Scalars`` per output (e.g. the friction torque ``Tf``)
``P/inputs/<name>``               ``Scalars`` per input (e.g. the engine torque ``Te``)
``P/mode``                        ``StateChange`` at the start and after every transition
                                  (static ``StateConfiguration``: every mode and its colour),
                                  on ``sim_time`` and ``event``
``P/modes/<element>``             composed models: each element's own mode, the same way
``P/transitions``                 ``TextLog``, one row per transition: time, ``from → to``,
                                  guard and its value, condition and its value, the state
                                  before and after
``P/events``                      ``AnyValues``, one row per transition: the exact float
                                  time ``t``, ``source``, ``target``, ``name``,
                                  ``guard``, ``direction``, ``guard_value``, ``condition``,
                                  ``condition_value``, ``immediate``,
                                  ``state_before.<state>``, ``state_after.<state>``
``P/levels/<name>``                ``Scalars``: the constant levels the guards compare a
                                  signal with (``Gamma`` against ``Tsf`` and ``-Tsf``), one
                                  series each, at the ends of every batch of samples
``P/log``                         ``TextLog``: start and end of the run (status, message)
================================  =========================================================

``sim_time`` is a duration timeline (integer nanoseconds, times rounded to the nearest
nanosecond); ``event`` is a sequence timeline: 0 at the start, ``k`` at the ``k``-th
transition, so transitions at one instant stay ordered. The exact times are the
``t`` column of ``P/events``.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import time
import uuid
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.blueprint.encodings import TextLogColumn

from ..core import NumericModel, Observer, Trajectory, Transition, simulate
from ..core.numeric import AFFINE, ModelLike, numeric_model
from ..core.options import WEB_VIEWER_PORT
from ..errors import PwsysError
from .export import with_unit

if TYPE_CHECKING:  # result types only: recordings draw results, they never compute them
    from ..analysis.orbit import PeriodicOrbit
    from ..analysis.sweep import SweepResult

__all__ = ["Level", "Panel", "RerunRecorder", "ViewerError", "default_blueprint",
           "overview_panels", "record_orbit", "record_sweep", "replay", "verify_rrd",
           "viewer_binary", "viewer_unavailable", "web_viewer_url"]

SIM_TIME = "sim_time"
EVENT = "event"
#: Mode colours (0xRRGGBBAA), in mode order; cycled for larger mode graphs. From Paul
#: Tol's colour-blind-safe schemes, ordered so that the first modes (stick, slip one
#: way, slip the other) stay far apart under simulated deuteranopia, protanopia and
#: tritanopia (CIELAB distance at least 44 between the first three; the red/green pair
#: used before fell to 15), all bright enough for rerun's dark background.
MODE_COLORS = (0xCCBB44FF, 0x33BBEEFF, 0xBB5566FF, 0xCC3311FF, 0x0072B2FF, 0x009988FF,
               0x999933FF, 0xAA3377FF, 0x88CCEEFF, 0xAA4499FF)
EVENT_COLOR = 0xBDBDBDFF  # transition markers: light grey, visible on dark and light themes
LEVEL_COLOR = 0x9E9E9EFF  # guard levels (+-Tsf): mid grey lines
#: Colours of the overview's signals, in panel order: Okabe-Ito (colour-blind safe),
#: the ones legible on rerun's dark background.
OVERVIEW_COLORS = (0x56B4E9FF, 0xE69F00FF, 0x009E73FF, 0xCC79A7FF, 0xF0E442FF, 0xD55E00FF)
#: Right of the run's end, this fraction of its length is left empty for the legends.
LEGEND_STRIP = 0.2
_GROUPS = ("states", "outputs", "inputs")


class ViewerError(PwsysError):
    """The rerun viewer cannot be started here (no display, or no viewer binary)."""


# ------------------------------------------------------------------ viewer binary, display
def viewer_unavailable() -> str:
    """Why the viewer cannot open a window here, or ``''`` if it can.

    On Linux and other X11/Wayland systems a window needs ``DISPLAY`` or
    ``WAYLAND_DISPLAY``; macOS and Windows sessions always have a window server.
    """
    if sys.platform.startswith(("win", "darwin")):
        return ""
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return ""
    return ("no display: neither DISPLAY nor WAYLAND_DISPLAY is set, so the rerun viewer "
            "cannot open a window here. Record to a file instead (--rerun FILE.rrd) and open "
            "it on a machine with a display: `pwsys replay FILE.rrd` or `rerun FILE.rrd`; "
            "or serve it to a browser from here: `pwsys replay FILE.rrd --web`")


def viewer_binary() -> str:
    """Path of the rerun viewer/CLI binary that ships with rerun-sdk.

    Looked up like ``python -m rerun_cli`` does: ``$RERUN_CLI_PATH``, else the
    binary inside the ``rerun_cli`` package, else ``rerun`` on ``PATH``.

    Raises
    ------
    ViewerError
        If no binary is found.
    """
    env = os.environ.get("RERUN_CLI_PATH")
    if env:
        return env
    suffix = ".exe" if sys.platform.startswith("win") else ""
    try:
        import rerun_cli
    except ImportError:
        rerun_cli = None
    if rerun_cli is not None:
        base = Path(rerun_cli.__file__).parent
        for cand in (base / "Rerun.app" / "Contents" / "MacOS" / "Rerun", base / f"rerun{suffix}"):
            if cand.is_file():
                return str(cand)
    found = shutil.which("rerun")
    if found:
        return found
    raise ViewerError("the rerun viewer binary was not found: it ships with rerun-sdk "
                      "(pip install 'rerun-sdk>=0.41'), or set RERUN_CLI_PATH")


def verify_rrd(path: str | os.PathLike[str], timeout: float = 120.0) -> tuple[bool, str]:
    """Check a recording with the viewer binary's own loader (``rerun rrd verify``).

    Parameters
    ----------
    path : path-like
        The ``.rrd`` file.
    timeout : float
        Seconds before the check is abandoned (counted as a failure).

    Returns
    -------
    (bool, str)
        Whether the file verified, and the tool's combined output.
    """
    try:
        proc = subprocess.run([viewer_binary(), "rrd", "verify", os.fspath(path)],
                              capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        return False, f"rerun rrd verify did not finish within {timeout:g} s"
    return proc.returncode == 0, (proc.stdout + proc.stderr).strip()


def replay(path: str | os.PathLike[str], *, wait: bool = True, web: bool = False,
           port: int = WEB_VIEWER_PORT) -> int:
    """Open a recording in the rerun viewer shipped with rerun-sdk (``rerun FILE``).

    Parameters
    ----------
    path : path-like
        The ``.rrd`` file.
    wait : bool
        Block until the viewer window is closed and return its exit code;
        otherwise return 0 as soon as it is started.
    web : bool
        Serve the web viewer instead (``rerun --serve-web``, no display needed): open
        ``http://localhost:PORT`` in a browser, here or through an SSH tunnel.
    port : int
        The web viewer's HTTP port.

    Returns
    -------
    int
        The viewer's exit code (0 if not waited for).

    Raises
    ------
    ViewerError
        If the file does not exist, there is no display, or no viewer binary.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ViewerError(f"cannot replay '{path}': no such file")
    if web:
        # The page alone opens rerun's welcome screen: the address must name the gRPC
        # server that holds the recording. Its port is a free one, not rerun's default
        # 9876, which a running viewer may hold.
        grpc = _free_port()
        cmd = [viewer_binary(), "--serve-web", "--web-viewer-port", str(int(port)),
               "--port", str(grpc), path]
        url = web_viewer_url(int(port), grpc)
        print(f"pwsys: serving the web viewer of '{path}' at {url} (open it in a browser; "
              f"through an SSH tunnel forward ports {int(port)} and {grpc}; Ctrl-C stops it)",
              file=sys.stderr, flush=True)
    else:
        reason = viewer_unavailable()
        if reason:
            raise ViewerError(f"cannot replay '{path}': {reason}")
        cmd = [viewer_binary(), path]
    if wait:
        return subprocess.call(cmd)
    subprocess.Popen(cmd, start_new_session=True)  # the viewer outlives this process
    return 0


def web_viewer_url(web_port: int, grpc_port: int, host: str = "localhost") -> str:
    """The address of a recording served by ``rerun --serve-web --web-viewer-port WEB
    --port GRPC FILE``: the page, told where the recording's gRPC server is."""
    return (f"http://{host}:{int(web_port)}/?url=rerun%2Bhttp%3A%2F%2F{host}%3A"
            f"{int(grpc_port)}%2Fproxy")


# ------------------------------------------------------------------------- helpers
def _free_port() -> int:
    """A TCP port nothing listens on now (the OS picks it)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _port_open(port: int, wait: float = 2.0) -> bool:
    """Whether something accepts connections on ``127.0.0.1:port`` within ``wait`` s."""
    end = time.monotonic() + wait
    while True:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.25):
                return True
        except OSError:
            if time.monotonic() >= end:
                return False
            time.sleep(0.1)


def _ns(t: np.ndarray | Sequence[float]) -> np.ndarray:
    """Seconds to ``timedelta64[ns]``, rounded to the nearest nanosecond.

    rerun converts float seconds by truncation, so ``0.003`` would become 2999999 ns.
    """
    return np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64).astype("timedelta64[ns]")


def _join(prefix: str, *parts: str) -> str:
    """An entity path ``prefix/part/...``; parts are escaped (``=``, spaces, ...)."""
    tail = "/".join(rr.escape_entity_path_part(p) for p in parts)
    head = prefix.rstrip("/")
    return f"{head}/{tail}" if tail else (head or "/")


def _prefix(entity_prefix: str) -> str:
    """A normalised entity prefix: ``""`` (the root) or ``/a/b``, each part escaped.

    Parts that already hold a backslash are taken as escaped by the caller.
    """
    parts = [q for q in entity_prefix.strip().split("/") if q]
    return "".join("/" + (q if "\\" in q else rr.escape_entity_path_part(q)) for q in parts)


def _fmt_state(names: Sequence[str], x: np.ndarray) -> str:
    return ", ".join(f"{n}={v:.6g}" for n, v in zip(names, x, strict=True))


def _transition_text(tr: Transition, names: Sequence[str]) -> str:
    cond = "" if tr.condition is None else f"; condition {tr.condition!r} = {tr.condition_value}"
    imm = " (immediate)" if tr.immediate else ""
    return (f"t={tr.t:.12g} s  {tr.source} → {tr.target}{imm}  guard {tr.guard!r} "
            f"{tr.direction} = {tr.guard_value:.3g}{cond}; "
            f"before: {_fmt_state(names, tr.state_before)}; "
            f"after: {_fmt_state(names, tr.state_after)}")


def _arrow(value: Any) -> pa.Array:
    """An explicitly typed arrow array for ``AnyValues``.

    rerun caches the type of every ``AnyValues`` key process-wide and warns when a
    key changes type (``f`` an int here, a float there); typed arrow arrays bypass
    that cache.
    """
    if isinstance(value, pa.Array):
        return value
    if value is None or isinstance(value, (str, bool, int, float, np.generic)):
        value = [value]
    arr = np.asarray(value)
    if arr.dtype.kind == "b":
        return pa.array(arr, pa.bool_())
    if arr.dtype.kind in "iu":
        return pa.array(arr.astype(np.int64), pa.int64())
    if arr.dtype.kind == "f":
        return pa.array(arr.astype(np.float64), pa.float64())
    return pa.array([None if v is None else str(v) for v in value], pa.string())


def _any(**values: Any) -> rr.AnyValues:
    """``AnyValues`` of one row, every value typed explicitly (see :func:`_arrow`)."""
    return rr.AnyValues(**{k: _arrow(v) for k, v in values.items()})


def _any_columns(**values: Any) -> Any:
    """``AnyValues.columns``, one row per element, every column typed explicitly."""
    return rr.AnyValues.columns(**{k: _arrow(v) for k, v in values.items()})


def _colors(n: int) -> np.ndarray:
    return np.array([MODE_COLORS[i % len(MODE_COLORS)] for i in range(n)], dtype=np.uint32)


def _full_range(timeline: str) -> rrb.VisibleTimeRange:
    return rrb.VisibleTimeRange(timeline, start=rrb.TimeRangeBoundary.infinite(),
                                end=rrb.TimeRangeBoundary.infinite())


def _group(model: NumericModel, name: str) -> str:
    """Entity group of a signal: ``states``, ``outputs`` or ``inputs`` (first match)."""
    for g, names in zip(_GROUPS, (model.state_names, model.output_names, model.input_names),
                        strict=True):
        if name in names:
            return g
    raise KeyError(f"no state, output or input '{name}' (have: "
                   f"{', '.join(model.state_names + model.output_names + model.input_names)})")


def _side_panels() -> tuple[rrb.BlueprintPanel, rrb.SelectionPanel, rrb.TimePanel]:
    # The time panel starts collapsed to its scrub bar (play, timeline choice, cursor):
    # enough to step through a run, and the plots get the height.
    return (rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(state="collapsed", timeline=SIM_TIME))


# ------------------------------------------------------------------ what goes in front
@dataclass(frozen=True)
class Level:
    """A constant a guard compares a signal with: ``Gamma - Tsf`` is ``Gamma`` at ``Tsf``."""

    label: str  #: the level as written in the guard (``Tsf``, ``-Tsf``), or its value
    value: float


@dataclass(frozen=True)
class Panel:
    """One time-series panel of the overview.

    Attributes
    ----------
    signals : tuple of (group, name)
        The signals drawn, ``group`` one of ``states``, ``outputs``, ``inputs``.
    levels : tuple of Level
        The guard levels drawn as horizontal lines (entity ``P/levels/<name>``).
    quantity : str or None
        The signal the levels belong to (a guard quantity), if any.
    title : str
        The panel's title, with the unit.
    """

    signals: tuple[tuple[str, str], ...]
    levels: tuple[Level, ...] = ()
    quantity: str | None = None
    title: str = ""


def _word(name: str, text: str) -> bool:
    return re.search(rf"(?<![\w.]){re.escape(name)}(?![\w.])", text) is not None


def _level_label(name: str, text: str, scale: float, value: float) -> str:
    """How the guard ``text`` writes the level of ``name``: ``Gamma - Tsf`` -> ``Tsf``."""
    rest = text.replace(" ", "")
    if abs(scale - 1.0) < 1e-12 and rest.startswith(name):
        m = re.fullmatch(r"([+-])([A-Za-z_]\w*|\d+(?:\.\d*)?(?:[eE][+-]?\d+)?)", rest[len(name):])
        if m:
            return m.group(2) if m.group(1) == "-" else "-" + m.group(2)
    return f"{value:.6g}"


def _affine_match(g: np.ndarray, r: np.ndarray, n: int) -> float | None:
    """``a`` with ``g = a r`` outside the constant column ``n`` (None if there is none)."""
    gv, rv = g.copy(), r.copy()
    gv[n] = rv[n] = 0.0
    rr_ = float(rv @ rv)
    if rr_ == 0.0 or not np.any(gv):
        return None
    a = float(gv @ rv) / rr_
    if a == 0.0 or np.linalg.norm(gv - a * rv) > 1e-9 * np.linalg.norm(gv):
        return None
    return a


def _guard_levels(model: NumericModel, keep: set[str] | None
                  ) -> dict[str, list[Level]]:
    """The signal each guard watches and the levels it compares it with, by signal.

    A guard row ``g`` (on ``z = [x, 1, generator]``) watches signal ``s`` of its mode
    when ``g = a (s - level)`` with a constant ``level``: the state ``delta1_dot`` at 0,
    the output ``Gamma`` at ``Tsf`` and ``-Tsf``. Among signals that match (in stick
    ``Tf`` equals ``Gamma``), the one the guard's text names wins, then a state.
    """
    st = model.structure
    n, names = st.n, st.signal_names
    rows = model.signal_rows[0]
    found: dict[str, list[Level]] = {}
    for m in range(st.n_modes):
        for j in range(int(st.n_guards[m])):
            g, text = model.guards[0, m, j], st.guard_text[m][j]
            best = None
            for s, name in enumerate(names):
                if st.signal_kind[m, s] != AFFINE or (keep is not None and name not in keep):
                    continue
                a = _affine_match(g, rows[m, s], n)
                if a is None:
                    continue
                rank = (not _word(name, text), s >= n, s)
                if best is None or rank < best[0]:
                    best = (rank, name, a, rows[m, s, n] - g[n] / a)
            if best is None:
                continue
            _, name, a, value = best
            levels = found.setdefault(name, [])
            if not any(np.isclose(value, lv.value, rtol=1e-12, atol=1e-300) for lv in levels):
                levels.append(Level(_level_label(name, text, a, float(value)), float(value)))
    return found


def _nonzero_levels(model: NumericModel, keep: Iterable[str] | None
                    ) -> dict[str, list[Level]]:
    """The guard levels other than zero (zero is the axis line itself), by signal."""
    found = _guard_levels(model, None if keep is None else set(keep))
    return {k: nz for k, v in found.items() if (nz := [x for x in v if x.value != 0.0])}


def _switched(model: NumericModel, quantity: str, keep: set[str] | None) -> list[str]:
    """Outputs that equal ``quantity`` in some modes and a constant in the others.

    The friction torque ``Tf``: ``Gamma`` while sticking, ``+-Tsf`` while slipping.
    """
    st = model.structure
    n, q = st.n, st.signal_names.index(quantity)
    rows = model.signal_rows[0]
    out = []
    for k, name in enumerate(st.output_names):
        s = n + k
        if s == q or (keep is not None and name not in keep):
            continue
        same = const = 0
        for m in range(st.n_modes):
            if st.signal_kind[m, s] != AFFINE or st.signal_kind[m, q] != AFFINE:
                break
            r = rows[m, s]
            if np.allclose(r, rows[m, q], rtol=1e-12, atol=0.0):
                same += 1
            elif not np.any(np.delete(r, n)):
                const += 1
            else:
                break
        else:
            if same and const:
                out.append(name)
    return out


def _displacement(model: NumericModel, s: int) -> int:
    """The state whose derivative is state ``s`` in some mode (``delta2`` for
    ``delta2_dot``), else ``s``: a degree of freedom is shown by its displacement."""
    e = np.zeros(model.N)
    e[s] = 1.0
    for m in range(model.structure.n_modes):
        for p in range(model.n):
            if p != s and np.array_equal(model.M[0, m, p], e):
                return p
    return s


def _grouped(model: NumericModel, name: str) -> tuple[str, str]:
    return _group(model, name), name


def overview_panels(model: NumericModel, *, signals: Iterable[str] | None = None,
                    max_panels: int = 4) -> list[Panel]:
    """The time-series panels a recording of ``model`` opens with, derived from its guards.

    In this order, at most ``max_panels``:

    1. each signal a guard compares with non-zero constant levels, with those levels
       and with the outputs that switch between it and constants (the stick test of a
       friction model: ``Tf`` and ``Gamma`` against ``+-Tsf``; a clearance ``x``
       against ``+-b``);
    2. each state a guard watches at zero (the slip speed ``delta1_dot``);
    3. the displacement of every other state the guards depend on (``delta2`` for
       ``Gamma``'s ``delta2`` and ``delta2_dot``), cyclic states left out.

    A model without guards gets its non-cyclic states.

    Parameters
    ----------
    model : NumericModel
        One parameter set (levels are its values).
    signals : iterable of str, optional
        Only these states/outputs/inputs were logged.
    max_panels : int
        At most this many panels.

    Returns
    -------
    list of Panel
    """
    st = model.structure
    keep = None if signals is None else set(signals)
    units = st.units
    levels = _guard_levels(model, keep)
    panels: list[Panel] = []
    # A clock (a state whose rate is 1 in every mode: a schedule's time) is no picture.
    one = np.zeros(model.N)
    one[st.n] = 1.0
    used: set[str] = {st.state_names[i] for i in range(st.n)
                      if all(np.array_equal(model.M[0, m, i], one) for m in range(st.n_modes))}
    for name, lv in _nonzero_levels(model, keep).items():  # 1: signals against levels
        if name in used:
            continue
        shown = [*_switched(model, name, keep), name] if name in st.output_names else [name]
        labels = [x.label for x in lv]
        if len(lv) == 2 and labels[1] in (f"-{labels[0]}", labels[0].lstrip("-")) \
                and lv[0].value == -lv[1].value:
            against = "±" + labels[0].lstrip("-")
        else:
            against = ", ".join(labels)
        title = with_unit(name, units, f"{' and '.join(shown)} against {against}")
        panels.append(Panel(tuple(_grouped(model, x) for x in shown), tuple(lv), name, title))
        used.update(shown)
    for name in levels:  # 2: states watched at zero
        if name in st.state_names and name not in used:
            panels.append(Panel((("states", name),), title=with_unit(name, units)))
            used.add(name)
    n = st.n
    depends: list[int] = []
    for m in range(st.n_modes):  # 3: what the guards depend on, as displacements
        for j in range(int(st.n_guards[m])):
            for s in np.flatnonzero(model.guards[0, m, j, :n]):
                p = _displacement(model, int(s))
                if p not in depends:
                    depends.append(p)
    if not any(int(k) for k in st.n_guards):
        depends = list(range(n))
    for p in depends:
        name = st.state_names[p]
        if name in used or st.cyclic[p] or (keep is not None and name not in keep):
            continue
        panels.append(Panel((("states", name),), title=with_unit(name, units)))
        used.add(name)
    return panels[:max_panels]


def _level_names(lv: Sequence[Level], unit: str) -> list[str]:
    """Legend names of a signal's levels; a pair ``+-X`` shares one (one legend entry)."""
    tail = f" {unit}" if unit else ""
    if len(lv) == 2 and lv[0].value == -lv[1].value:
        pos = lv[0] if lv[0].value > 0 else lv[1]
        name = f"±{pos.label.lstrip('-')} = ±{pos.value:.6g}{tail}"
        return [name, name]
    return [f"{x.label} = {x.value:.6g}{tail}" for x in lv]


def _time_axis(time_range: tuple[float, float] | None, strip: float) -> rrb.TimeAxis | None:
    """The run's extent plus ``strip`` of it on the right, where legends sit off the data.

    (Not linked across views: a linked axis takes the data's range and drops the strip.)
    """
    if time_range is None:
        return None
    t0, t1 = (float(t) for t in time_range)
    span = t1 - t0 if t1 > t0 else 1.0
    return rrb.TimeAxis(view_range=rrb.TimeRange(
        start=rrb.TimeRangeBoundary.absolute(seconds=t0),
        end=rrb.TimeRangeBoundary.absolute(seconds=t1 + strip * span)))


def default_blueprint(model: NumericModel, entity_prefix: str = "", *,
                      signals: Iterable[str] | None = None,
                      panels: Sequence[Sequence[str]] | None = None,
                      time_range: tuple[float, float] | None = None) -> rrb.Blueprint:
    """The layout a recording of one run opens with.

    Two tabs. **overview** (open): the panels of :func:`overview_panels` stacked over
    the full width (for the driveline: ``Tf`` and ``Gamma`` against ``+-Tsf``, the slip
    speed ``delta1_dot``, ``delta2``), the mode track directly under them, and tabs
    with the transition log and the table of exact event data. With ``time_range``
    every time axis of the overview spans the run plus a strip on the right that holds
    the legends (names with units), so they cover no data, and the title bars give
    their height to the plots; without it the panels carry titles and no legends.
    **more signals**: every other state | output | input in three columns, titled
    with name and unit (``(input)`` or ``(output)`` where both have one name,
    ``(constant)`` for a constant input), no legends. Each transition is marked on
    every single-signal curve. The time panel starts collapsed, on ``sim_time``.

    Parameters
    ----------
    model : NumericModel
        Gives the names, units, guards and guard levels.
    entity_prefix : str
        Where the run was logged (``RerunRecorder(entity_prefix=...)``).
    signals : iterable of str, optional
        Only these states/outputs/inputs were logged (default: all).
    panels : sequence of sequences of str, optional
        The overview's panels instead, e.g. ``[["Tf", "Gamma"], ["delta2"]]``
        (a guard quantity's levels are added to its panel).
    time_range : (float, float), optional
        Start and end of the run (s).

    Returns
    -------
    rerun.blueprint.Blueprint
    """
    p = _prefix(entity_prefix)
    keep = None if signals is None else set(signals)
    st = model.structure
    units = st.units
    axis = _time_axis(time_range, LEGEND_STRIP)
    # Without the run's extent there is no strip for the legends: titles name the curves.
    titled = axis is None
    legend = rrb.PlotLegend(corner=rrb.Corner2D.RightTop, visible=not titled)
    if panels is None:
        front = overview_panels(model, signals=keep)
    else:
        levels = {k: tuple(v) for k, v in _nonzero_levels(model, keep).items()}
        front = []
        for names in panels:
            if not names:
                continue
            q = next((x for x in names if levels.get(x)), None)
            front.append(Panel(tuple(_grouped(model, x) for x in names),
                               levels.get(q, ()) if q else (), q,
                               with_unit(q or names[0], units, ", ".join(names))))

    def series(panel: Panel, markers: bool, **layout: Any) -> rrb.TimeSeriesView:
        paths = [_join(p, g, x) for g, x in panel.signals]
        contents = [q + "/**" if markers else q for q in paths]
        if panel.levels and panel.quantity:
            contents.append(_join(p, "levels", panel.quantity))
        return rrb.TimeSeriesView(name=panel.title, origin=paths[0] if len(paths) == 1
                                  else (p or "/"), contents=contents, **layout)

    # No title bars in the overview: the legends name every curve with its unit, and the
    # height goes to the plots (rerun labels a y axis only where its ticks are far enough
    # apart). A panel with levels compares curves: transition markers would clutter it.
    views: list[rrb.View] = [series(x, not x.levels, axis_x=axis, plot_legend=legend,
                                    titlebar=titled) for x in front]
    # An explicit full range: the state timeline may otherwise open on part of the run
    # (rerun issue #12763).
    views.append(rrb.StateTimelineView(origin=_join(p, "mode"), name="mode",
                                       time_ranges=_full_range(SIM_TIME), time_view=axis,
                                       titlebar=titled))
    tracks = [0.9]
    if st.regions:  # a composed model: each element's own mode, one lane each
        views.append(rrb.StateTimelineView(origin=_join(p, "modes"), name="element modes",
                                           time_ranges=_full_range(SIM_TIME),
                                           time_view=axis, titlebar=titled))
        tracks.append(0.45 * len(st.regions))
    views.append(rrb.Tabs(
        rrb.TextLogView(origin=p or "/", name="transitions",
                        contents=[_join(p, "transitions"), _join(p, "log")],
                        # The entity path says nothing the text does not: room for it.
                        columns=rrb.TextLogColumns(text_log_columns=[
                            TextLogColumn("EntityPath", visible=False), "LogLevel", "Body"]),
                        format_options=rrb.archetypes.TextLogFormat(monospace_body=True)),
        rrb.DataframeView(origin=_join(p, "events"), name="events (exact)",
                          query=rrb.archetypes.DataframeQuery(timeline=EVENT))))
    overview = rrb.Vertical(*views, name="overview",
                            row_shares=[2.6] * len(front) + tracks + [1.8])

    shown = {x for panel in front for x in panel.signals}
    groups = list(zip(_GROUPS, (st.state_names, st.output_names, st.input_names), strict=True))
    count: dict[str, int] = {}
    for _, names in groups:
        for x in names:
            count[x] = count.get(x, 0) + 1
    columns = []
    for g, names in groups:
        rest = []
        for x in names:
            if (g, x) in shown or (keep is not None and x not in keep):
                continue
            extra = []
            if count[x] > 1:  # an input and an output of one name (the engine torque Te)
                extra.append(g[:-1])
            if g == "inputs" and not np.any(np.delete(model.input_rows[0, names.index(x)],
                                                      model.n)):
                extra.append("constant")
            label = x + (f" ({', '.join(extra)})" if extra else "")
            # Narrow panels: no room for a legend strip; the title names the signal.
            rest.append(series(Panel(((g, x),), title=with_unit(x, units, label)), True,
                               axis_x=_time_axis(time_range, 0.0),
                               plot_legend=rrb.PlotLegend(visible=False)))
        if rest:
            columns.append(rrb.Vertical(*rest, name=g))
    tabs: list[rrb.Container] = [overview]
    if columns:
        tabs.append(rrb.Horizontal(*columns, name="more signals"))
    return rrb.Blueprint(rrb.Tabs(*tabs, active_tab=0), *_side_panels())


# ------------------------------------------------------------------------ the recorder
class RerunRecorder(Observer):
    """An engine observer that streams a run to a rerun recording.

    Samples and transitions are buffered and sent in bulk with ``send_columns``:
    when ``flush_interval`` seconds of wall time have passed (so a spawned viewer
    follows the run live), when ``max_buffer`` samples are waiting, and at the end
    of the run. The file is finalised (footer written) in :meth:`on_end` when
    ``close_on_end`` is true, else by :meth:`close` or leaving a ``with`` block.

    Parameters
    ----------
    path : path-like, optional
        ``.rrd`` file to write.
    spawn : bool
        Also start the viewer shipped with rerun-sdk and stream to it live.
    application_id : str
        rerun application id (blueprints are stored per application).
    recording_name : str, optional
        Shown in the viewer's recording list (default: the model's name and
        ``parameters``).
    recording_id : str, optional
        Default: a random UUID (never the process-wide default, which
        subprocesses would share).
    entity_prefix : str
        Root of every entity of this run, e.g. ``"/sweep/f=7.0"``, so that
        several runs can share one recording (see :meth:`child`).
    parameters : mapping, optional
        Parameter overrides of the run, logged as given (property ``overrides``);
        the values the model used are logged as property ``parameters``.
    signals : iterable of str, optional
        Log only these states/outputs/inputs (default: all). Mode, transitions
        and events are always logged.
    blueprint : bool or rerun.blueprint.Blueprint
        ``True``: :func:`default_blueprint` for the model over the run's extent, sent
        as soon as that is known (the first progress report, else the end); a
        blueprint: sent now; ``False``: none.
    flush_interval : float or None
        Wall-clock seconds between sends during a run (``None``: only at
        ``max_buffer`` and at the end).
    max_buffer : int
        Samples buffered before they are sent.
    close_on_end : bool
        Finalise the recording when a run ends; ``False`` to log several runs.
    spawn_port : int
        Port of the spawned viewer.
    flush_timeout : float
        Seconds :meth:`close` waits for a spawned viewer to take the data.
    stream : rerun.RecordingStream, optional
        Log into this stream instead of creating one (it is not closed here).

    Raises
    ------
    ViewerError
        ``spawn=True`` without a display or viewer binary.
    OSError
        The file cannot be created.
    ValueError
        Neither ``path``, ``spawn`` nor ``stream`` given.

    Examples
    --------
    >>> with RerunRecorder("run.rrd") as rec:                 # doctest: +SKIP
    ...     pwsys.simulate(model, 20, params={"f": 7}, dt_out=1e-3, observer=rec)
    """

    def __init__(self, path: str | os.PathLike[str] | None = None, *, spawn: bool = False,
                 application_id: str = "pwsys", recording_name: str | None = None,
                 recording_id: str | None = None, entity_prefix: str = "",
                 parameters: Mapping[str, float | str] | None = None,
                 signals: Iterable[str] | None = None,
                 blueprint: bool | rrb.Blueprint = True,
                 flush_interval: float | None = 0.5, max_buffer: int = 250_000,
                 close_on_end: bool = True, spawn_port: int = 9876,
                 flush_timeout: float = 60.0,
                 stream: rr.RecordingStream | None = None) -> None:
        if path is None and not spawn and stream is None:
            raise ValueError("RerunRecorder needs a path, spawn=True, or a stream")
        self.path = None if path is None else os.fspath(path)
        self.prefix = _prefix(entity_prefix)
        self.parameters = dict(parameters) if parameters else {}
        self.signals = None if signals is None else frozenset(signals)
        self.blueprint = blueprint
        self.recording_name = recording_name
        self.flush_interval = flush_interval
        self.max_buffer = int(max_buffer)
        self.close_on_end = close_on_end
        self.owns_stream = stream is None
        self.flush_timeout = float(flush_timeout)
        self.live = False
        self.closed = False
        self._started_prefixes: set[str] = set()
        self._reset_run()
        if stream is not None:
            self.stream = stream
            return
        if self.path is not None:
            parent = os.path.dirname(os.path.abspath(self.path))
            if not os.path.isdir(parent) or os.path.isdir(self.path):
                raise OSError(f"cannot write the recording '{self.path}': "
                              + ("it is a directory" if os.path.isdir(self.path)
                                 else f"directory '{parent}' does not exist"))
        if spawn:
            reason = viewer_unavailable()
            if reason:
                raise ViewerError(f"cannot spawn the rerun viewer: {reason}")
        # send_properties=False: no wall-clock start time in the file; the name and
        # parameters are sent explicitly. Log time and tick off too: deterministic content.
        self.stream = rr.RecordingStream(application_id,
                                         recording_id=recording_id or str(uuid.uuid4()),
                                         send_properties=False)
        self.stream.set_log_time_enabled(False)
        self.stream.set_log_tick_enabled(False)
        sinks: list[Any] = []
        if self.path is not None:
            sinks.append(rr.FileSink(self.path))
        self.live = False
        if spawn:
            rr.spawn(port=spawn_port, connect=False, executable_path=viewer_binary(),
                     recording=self.stream)
            # rr.spawn only warns when the viewer fails to start (e.g. it cannot reach the
            # X server); a sink to a viewer that is not there would block the final flush.
            # (rr.spawn has waited for the port already: a short look is enough.)
            if _port_open(spawn_port, wait=0.5):
                sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{spawn_port}/proxy"))
                self.live = True
            elif self.path is None:
                raise ViewerError(f"the rerun viewer did not start (nothing listens on port "
                                  f"{spawn_port}); see its messages above")
            else:
                warnings.warn(f"the rerun viewer did not start; recording to {self.path} only",
                              RuntimeWarning, stacklevel=2)
        bp = blueprint if isinstance(blueprint, rrb.Blueprint) else None
        try:
            self.stream.set_sinks(*sinks, default_blueprint=bp)
        except RuntimeError as exc:  # e.g. the file cannot be created
            raise OSError(f"cannot open the recording sinks: {exc}") from exc
        if recording_name:
            self.stream.send_recording_name(recording_name)
        if self.parameters and not self.prefix:
            self.stream.send_property("overrides", self._overrides())

    def _overrides(self) -> rr.AnyValues:
        # As given (numbers or expressions such as "0.1*I1"): strings, one type for all.
        return _any(**{k: str(v) for k, v in self.parameters.items()})

    # -------------------------------------------------------------- sharing a stream
    def child(self, entity_prefix: str, *, parameters: Mapping[str, float | str] | None = None,
              signals: Iterable[str] | None = None) -> RerunRecorder:
        """A recorder for another run in the same recording, under ``entity_prefix``.

        It never closes the shared stream; close this (parent) recorder at the end.
        """
        return RerunRecorder(entity_prefix=entity_prefix, parameters=parameters,
                             signals=self.signals if signals is None else signals,
                             blueprint=False, flush_interval=self.flush_interval,
                             max_buffer=self.max_buffer, close_on_end=False,
                             stream=self.stream)

    # ------------------------------------------------------------------ observer API
    def _send_blueprint(self, t_end: float | None) -> None:
        """The default layout, once per run, spanning ``t0 .. t_end``."""
        if not self._blueprint_due or self.model is None:
            return
        self._blueprint_due = False
        span = None if t_end is None or not np.isfinite(t_end) else (self._t0, float(t_end))
        self.stream.send_blueprint(default_blueprint(self.model, self.prefix,
                                                     signals=self.signals, time_range=span),
                                   make_active=True, make_default=True)

    def _reset_run(self) -> None:
        self.model: NumericModel | None = None
        self._levels: dict[str, tuple[list[Level], str]] = {}
        self._blueprint_due = False
        self._t0 = 0.0
        self._t_last: float | None = None
        self._t: list[np.ndarray] = []
        self._x: list[np.ndarray] = []
        self._y: list[np.ndarray] = []
        self._rows = 0
        self._tr: list[Transition] = []
        self._mode_t: list[float] = []
        self._mode_seq: list[int] = []
        self._regions: dict[str, dict[str, str]] = {}  # element -> its mode per mode
        self._mode_name: list[str] = []
        self._events = 0
        self._last_flush = time.monotonic()

    def on_start(self, model: NumericModel, t0: float, x0: np.ndarray, mode: str) -> None:
        """Log the run's static parts (names, colours, parameters) and the initial mode."""
        self._check_open()
        self._reset_run()
        self.model = model
        keep = self.signals
        if keep is not None:
            unknown = sorted(keep - set(model.state_names + model.output_names
                                        + model.input_names))
            if unknown:  # a typo would otherwise log nothing, silently
                raise KeyError(f"no state, output or input {', '.join(map(repr, unknown))} "
                               f"in model '{model.name}'")
        self._cols = {g: [i for i, n in enumerate(ns) if keep is None or n in keep]
                      for g, ns in zip(_GROUPS, (model.state_names, model.output_names,
                                                 model.input_names), strict=True)}
        rec, p = self.stream, self.prefix
        units = model.structure.units
        # The guard levels (+-Tsf) of the logged signals, drawn as lines on their panels.
        self._levels = {name: (lv, units.get(name, ""))
                        for name, lv in _nonzero_levels(model, keep).items()}
        if p not in self._started_prefixes:  # static data once per entity tree
            self._started_prefixes.add(p)
            front = [x for panel in overview_panels(model, signals=keep)
                     for x in panel.signals]
            colors = {x: OVERVIEW_COLORS[k % len(OVERVIEW_COLORS)]
                      for k, x in enumerate(dict.fromkeys(front))}
            for g, ns in zip(_GROUPS, (model.state_names, model.output_names,
                                       model.input_names), strict=True):
                for i in self._cols[g]:
                    path = _join(p, g, ns[i])
                    color = colors.get((g, ns[i]))
                    rec.log(path, rr.SeriesLines(
                        names=[with_unit(ns[i], units)],
                        colors=None if color is None else np.array([color], dtype=np.uint32)),
                        static=True)
                    # Markers where the curve meets a transition: the events on every plot.
                    rec.log(path + "/events", rr.SeriesPoints(
                        names=[f"{ns[i]} at transitions"], markers=["circle"],
                        marker_sizes=[3.0], colors=np.array([EVENT_COLOR], dtype=np.uint32)),
                        static=True)
            rec.log(_join(p, "mode"), rr.StateConfiguration(
                values=list(model.mode_names), colors=_colors(len(model.mode_names))), static=True)
            # A composed model: a track per element beside the combination's.
            self._regions = {el: dict(zip(model.mode_names, modes, strict=True))
                             for el, modes in model.structure.regions}
            for el, modes in model.structure.regions:
                own = list(dict.fromkeys(modes))
                rec.log(_join(p, "modes", el), rr.StateConfiguration(
                    values=own, colors=_colors(len(own))), static=True)
            info = _any(model=model.name, **{k: pa.array(list(v), pa.string()) for k, v in (
                ("states", model.state_names), ("outputs", model.output_names),
                ("inputs", model.input_names), ("modes", model.mode_names),
                ("units", [f"{k}={v}" for k, v in units.items()]))})
            values = model.parameter_values()
            params = _any(**{k: float(v) for k, v in values.items()})
            if p:
                rec.log(_join(p, "parameters"), params, static=True)
                if self.parameters:
                    rec.log(_join(p, "overrides"), self._overrides(), static=True)
                rec.log(_join(p, "model"), info, static=True)
            else:
                if values:
                    rec.send_property("parameters", params)
                rec.send_property("model", info)
                if self.recording_name is None and self.owns_stream:
                    extra = ", ".join(f"{k}={v}" for k, v in self.parameters.items())
                    rec.send_recording_name(model.name + (f" ({extra})" if extra else ""))
            for name, (lv, unit) in self._levels.items():
                rec.log(_join(p, "levels", name), rr.SeriesLines(
                    names=_level_names(lv, unit), widths=[1.0] * len(lv),
                    colors=np.array([LEVEL_COLOR] * len(lv), dtype=np.uint32)), static=True)
            # Sent once the run's extent is known (on_progress, on_end or close): the
            # time axes then leave room for the legends.
            self._blueprint_due = self.blueprint is True and self.owns_stream
        self._t0 = float(t0)
        self._mode_t.append(float(t0))
        self._mode_seq.append(0)
        self._mode_name.append(mode)
        rec.send_columns(_join(p, "log"), indexes=[rr.TimeColumn(SIM_TIME, duration=_ns([t0])),
                                                    rr.TimeColumn(EVENT, sequence=[0])],
                         columns=rr.TextLog.columns(
                             text=[f"start at t={t0:.12g} s in mode {mode}, state "
                                   f"{_fmt_state(model.state_names, x0)}"], level=["INFO"]))

    def on_samples(self, mode: str, t: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        """Buffer the samples of one segment (sent in bulk, see :meth:`flush`)."""
        # The engine hands over fresh arrays per segment, so keeping references is safe.
        self._t.append(t)
        self._x.append(x)
        self._y.append(y)
        self._rows += len(t)
        if self._rows >= self.max_buffer:
            self._flush_samples()

    def on_transition(self, transition: Transition) -> None:
        """Buffer one transition (mode track, text log and exact event data)."""
        self._events += 1
        self._tr.append(transition)
        self._mode_t.append(transition.t)
        self._mode_seq.append(self._events)
        self._mode_name.append(transition.target)

    def on_progress(self, t: float, t_end: float) -> None:
        """Send what is buffered every ``flush_interval`` seconds of wall time."""
        self._send_blueprint(t_end)
        if self.flush_interval is not None and \
                time.monotonic() - self._last_flush >= self.flush_interval:
            self.flush()

    def on_end(self, trajectory: Trajectory) -> None:
        """Send the rest, log the run's status; finalise the file if ``close_on_end``."""
        self._send_blueprint(trajectory.final_time)
        self.flush()
        if self.model is not None:
            level = "INFO" if trajectory.completed else "WARN"
            text = (f"end at t={trajectory.final_time:.12g} s in mode "
                    f"{trajectory.mode_names[trajectory.final_mode]}: {trajectory.status}, "
                    f"{len(trajectory.transitions)} transitions"
                    + (f"; {trajectory.message}" if trajectory.message else ""))
            self.stream.send_columns(
                _join(self.prefix, "log"),
                indexes=[rr.TimeColumn(SIM_TIME, duration=_ns([trajectory.final_time])),
                         rr.TimeColumn(EVENT, sequence=[self._events])],
                columns=rr.TextLog.columns(text=[text], level=[level]))
        if self.close_on_end:
            self.close()

    # ---------------------------------------------------------------------- sending
    def flush(self) -> None:
        """Send every buffered sample and transition now."""
        self._flush_samples()
        self._flush_events()
        self._last_flush = time.monotonic()

    def _flush_samples(self) -> None:
        if not self._t or self.model is None:
            return
        model, rec, p = self.model, self.stream, self.prefix
        T = np.concatenate(self._t) if len(self._t) > 1 else self._t[0]
        X = np.vstack(self._x) if len(self._x) > 1 else self._x[0]
        Y = np.vstack(self._y) if len(self._y) > 1 else self._y[0]
        self._t, self._x, self._y, self._rows = [], [], [], 0
        self._t_last = float(T[-1]) if len(T) else self._t_last
        index = [rr.TimeColumn(SIM_TIME, duration=_ns(T))]
        if len(T):  # a level is a straight line: its two ends per batch draw it
            ends = [rr.TimeColumn(SIM_TIME, duration=_ns([T[0], T[-1]]))]
            for name, (lv, _) in self._levels.items():
                rec.send_columns(_join(p, "levels", name), indexes=ends,
                                 columns=rr.Scalars.columns(scalars=np.tile(
                                     [x.value for x in lv], (2, 1))))
        groups = {"states": (model.state_names, X), "outputs": (model.output_names, Y)}
        if self._cols["inputs"]:
            # Inputs are rows on the augmented state z = [x, generator(t)].
            U = model.inputs(np.hstack([X, model.generator(T)]))
            groups["inputs"] = (model.input_names, U)
        for g, (names, data) in groups.items():
            for i in self._cols[g]:
                rec.send_columns(_join(p, g, names[i]), indexes=index,
                                 columns=rr.Scalars.columns(scalars=np.ascontiguousarray(
                                     data[:, i])))

    def _flush_events(self) -> None:
        if self.model is None:
            return
        rec, p = self.stream, self.prefix
        if self._mode_t:
            indexes = [rr.TimeColumn(SIM_TIME, duration=_ns(self._mode_t)),
                       rr.TimeColumn(EVENT, sequence=self._mode_seq)]
            rec.send_columns(_join(p, "mode"), indexes=indexes,
                             columns=rr.StateChange.columns(state=self._mode_name))
            for el, of in self._regions.items():
                rec.send_columns(_join(p, "modes", el), indexes=indexes,
                                 columns=rr.StateChange.columns(
                                     state=[of[m] for m in self._mode_name]))
            self._mode_t, self._mode_seq, self._mode_name = [], [], []
        trs = self._tr
        if not trs:
            return
        self._tr = []
        names = self.model.state_names
        first = self._events - len(trs) + 1
        index = [rr.TimeColumn(SIM_TIME, duration=_ns([tr.t for tr in trs])),
                 rr.TimeColumn(EVENT, sequence=np.arange(first, self._events + 1))]
        rec.send_columns(_join(p, "transitions"), indexes=index, columns=rr.TextLog.columns(
            text=[_transition_text(tr, names) for tr in trs], level=["INFO"] * len(trs)))
        before = np.array([tr.state_before for tr in trs])
        after = np.array([tr.state_after for tr in trs])
        times = np.array([tr.t for tr in trs])
        for g, (labels, vals) in self._at_events(trs, times, before).items():
            for i in self._cols[g]:
                rec.send_columns(_join(p, g, labels[i], "events"), indexes=index[:1],
                                 columns=rr.Scalars.columns(scalars=np.ascontiguousarray(
                                     vals[:, i])))
        data: dict[str, Any] = {
            "t": times,
            "source": [tr.source for tr in trs], "target": [tr.target for tr in trs],
            "name": [tr.name for tr in trs], "guard": [tr.guard for tr in trs],
            "direction": [tr.direction for tr in trs],
            "guard_value": np.array([tr.guard_value for tr in trs]),
            # Typed arrays: a column of Nones alone would have no type and be dropped.
            "condition": pa.array([tr.condition for tr in trs], type=pa.string()),
            "condition_value": pa.array([tr.condition_value for tr in trs], type=pa.bool_()),
            "immediate": np.array([tr.immediate for tr in trs]),
        }
        for i, n in enumerate(names):
            data[f"state_before.{n}"] = before[:, i]
            data[f"state_after.{n}"] = after[:, i]
        rec.send_columns(_join(p, "events"), indexes=index, columns=_any_columns(**data))

    def _at_events(self, trs: Sequence[Transition], times: np.ndarray, before: np.ndarray
                   ) -> dict[str, tuple[tuple[str, ...], np.ndarray]]:
        """Every logged signal just before each transition (where its curve meets the event).

        Outputs are evaluated in the source mode on the state before the reset,
        inputs from the exact generator state at the event time.
        """
        model = self.model
        assert model is not None
        out = {"states": (model.state_names, before)}
        if not (self._cols["outputs"] or self._cols["inputs"]):
            return out
        Z = np.hstack([before, model.generator(times)])
        if self._cols["outputs"]:
            index = {name: i for i, name in enumerate(model.mode_names)}
            src = np.array([index[tr.source] for tr in trs])
            Y = np.empty((len(trs), len(model.output_names)))
            for m in np.unique(src):
                sel = src == m
                Y[sel] = model.signals(int(m), Z[sel])[:, model.n:]
            out["outputs"] = (model.output_names, Y)
        if self._cols["inputs"]:
            out["inputs"] = (model.input_names, model.inputs(Z))
        return out

    # -------------------------------------------------------------------- lifetime
    def _check_open(self) -> None:
        if self.closed:
            raise RuntimeError("this RerunRecorder is closed")

    def close(self) -> None:
        """Send what is buffered and, if this recorder owns the stream, finalise it.

        Flushes rerun's pipeline and disconnects its sinks, which writes the
        ``.rrd`` footer. Safe to call more than once.
        """
        if self.closed:
            return
        self.flush()
        self._send_blueprint(self._t_last)  # a run that never ended (an exception)
        self.closed = True
        if self.owns_stream:
            try:
                # Bounded when a viewer is attached: a vanished viewer must not hang the run.
                self.stream.flush(timeout_sec=self.flush_timeout if self.live else 1e38)
            except RuntimeError as exc:  # a spawned viewer closed or never reachable
                if self.path is None:
                    raise ViewerError(f"the rerun viewer did not receive the run: {exc}") from exc
                warnings.warn(f"rerun viewer connection lost ({exc}); the file {self.path} "
                              "is still written", RuntimeWarning, stacklevel=2)
            # Disconnecting drops the sinks: the file sink writes its footer (chunk manifest).
            self.stream.disconnect()

    def __enter__(self) -> RerunRecorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


# ------------------------------------------------------------------ orbits and sweeps
def _recorder(path_or_recorder: str | os.PathLike[str] | RerunRecorder | None,
              entity_prefix: str,
              signals: Iterable[str] | None, kwargs: dict[str, Any]
              ) -> tuple[RerunRecorder, RerunRecorder, bool]:
    """(root, run observer, owned): a recorder to log one run into."""
    if isinstance(path_or_recorder, RerunRecorder):
        root = path_or_recorder
        return root, root.child(entity_prefix or root.prefix, signals=signals), False
    root = RerunRecorder(path_or_recorder, close_on_end=False, **kwargs)
    return root, root.child(entity_prefix, signals=signals), True


def _orbit_values(orbit: PeriodicOrbit | Any) -> dict[str, Any]:
    """The metrics of an orbit (a PeriodicOrbit or a SweepPoint) as AnyValues columns."""
    mults = np.array([complex(*m) if isinstance(m, list | tuple) else complex(m)
                      for m in orbit.floquet_multipliers], dtype=complex)
    forcing = getattr(orbit, "forcing_period", None)
    vals: dict[str, Any] = {
        "converged": orbit.converged, "method": orbit.method,
        "period": float(orbit.period) if orbit.period is not None else float("nan"),
        "periods": int(orbit.periods) if orbit.periods is not None else 0,
        "residual": float(orbit.residual), "iterations": int(orbit.iterations),
        "stable": pa.array([orbit.stable], type=pa.bool_()),
        "floquet_moduli": np.abs(mults).astype(float) if len(mults)
        else pa.array([], type=pa.float64()),
        "transitions_per_period": float(orbit.transitions_per_period),
        "t0": float(orbit.t0), "mode0": orbit.mode0,
        "message": orbit.message,
    }
    if forcing is not None:
        vals["forcing_period"] = float(forcing)
    for m, frac in orbit.mode_fraction.items():
        vals[f"mode_fraction.{m}"] = float(frac)
    for name, st in orbit.outputs.items():
        items = st.as_dict() if hasattr(st, "as_dict") else st
        for k, v in items.items():
            vals[f"{name}.{k}"] = float(v)
    return vals


def _log_period(root: RerunRecorder, obs: RerunRecorder, model: NumericModel, orbit: Any,
                samples: int) -> Trajectory:
    """One stored period of an orbit simulated again (no search) and its metrics logged."""
    period = orbit.period if orbit.period is not None else orbit.forcing_period
    traj = simulate(model, orbit.t0 + period, t0=orbit.t0, x0=np.asarray(orbit.x0),
                    mode=orbit.mode0, dt_out=period / max(int(samples), 1), observer=obs)
    vals = _any(**_orbit_values(orbit))
    root.stream.log(_join(obs.prefix, "orbit"), vals, static=True)
    if not obs.prefix:
        root.stream.send_property("orbit", vals)
    return traj


def record_orbit(orbit: PeriodicOrbit, model: ModelLike,
                 path_or_recorder: str | os.PathLike[str] | RerunRecorder | None, *,
                 samples: int = 1000, entity_prefix: str = "",
                 signals: Iterable[str] | None = None, **recorder_kwargs: Any) -> Trajectory:
    """Log one period of a periodic steady state, with its metrics.

    The orbit is simulated again from ``orbit.x0`` in ``orbit.mode0`` at ``orbit.t0``
    over ``orbit.period`` with the recorder as observer (one run, no search); the
    orbit's metrics (period, residual, stability, Floquet moduli, mode fractions,
    max/min/mean/rms of every signal) go to ``<prefix>/orbit`` as static
    ``AnyValues`` and, at the recording's root, to the recording property ``orbit``.

    Parameters
    ----------
    orbit : PeriodicOrbit
        From :func:`pwsys.steady_state`.
    model : model from ``pwsys.load``, or NumericModel
        The model (a loaded model is evaluated at the orbit's parameters).
    path_or_recorder : path-like, RerunRecorder or None
        A new ``.rrd`` file (finalised before returning), an open recorder
        (left open; the orbit is logged under ``entity_prefix`` or its prefix), or
        None with ``spawn=True`` (viewer only).
    samples : int
        Samples over the orbit (``dt_out = period / samples``).
    entity_prefix : str
        Root of the orbit's entities.
    signals : iterable of str, optional
        Only these states/outputs/inputs (default: all).
    **recorder_kwargs
        Passed to :class:`RerunRecorder` when a path is given (``spawn``,
        ``application_id``, ``recording_name``, ``parameters``, ...).

    Returns
    -------
    Trajectory
        The simulated orbit.
    """
    nm = model if isinstance(model, NumericModel) else numeric_model(model, orbit.parameters)
    kwargs = dict(recorder_kwargs)
    if "blueprint" not in kwargs:
        period = orbit.period if orbit.period is not None else orbit.forcing_period
        kwargs["blueprint"] = default_blueprint(nm, entity_prefix, signals=signals,
                                                time_range=(orbit.t0, orbit.t0 + period))
    kwargs.setdefault("recording_name", f"{nm.name} steady state")
    root, obs, owned = _recorder(path_or_recorder, entity_prefix, signals, kwargs)
    try:
        return _log_period(root, obs, nm, orbit, samples)
    finally:
        if owned:
            root.close()


def _labels(name: str, values: Sequence[float]) -> list[str]:
    """``name=value`` path parts with the fewest digits that keep them distinct."""
    for digits in range(4, 18):
        labels = [f"{name}={v:.{digits}g}" for v in values]
        if len(set(labels)) == len(labels):
            return labels
    return [f"{name}={v!r}#{i}" for i, v in enumerate(values)]


def _curve_labels(results: Sequence[SweepResult]) -> list[str]:
    """Entity names of the curves of a family: the fixed parameters that differ."""
    if len(results) == 1:
        return [""]
    keys = sorted({k for r in results for k in r.fixed})
    varying = [k for k in keys if len({str(r.fixed.get(k)) for r in results}) > 1]
    labels = [",".join(f"{k}={r.fixed.get(k, 'default')}" for k in varying) for r in results]
    if not varying or len(set(labels)) != len(labels):
        labels = [f"curve{k}" for k in range(len(results))]
    return labels


def record_sweep(results: Sequence[SweepResult],
                 model: ModelLike,
                 path_or_recorder: str | os.PathLike[str] | RerunRecorder | None, *,
                 outputs: Sequence[str] | None = None, orbits: bool | int = True,
                 samples: int = 400, stats: Sequence[str] = ("max", "min", "rms"),
                 **recorder_kwargs: Any) -> None:
    """Log steady-state sweeps: the response curves and the orbit of each point.

    Entities (``C`` is ``/sweep`` for one curve, ``/sweep/<label>`` per curve of a
    family, labelled by the fixed parameters that differ, e.g. ``Tsf=250``):

    * ``C/response/<output>/<stat>``: ``Scalars`` on the parameter timeline;
    * ``C/response/transitions_per_period``, ``C/response/mode_fraction/<mode>``;
    * ``C/points``: ``AnyValues`` per point: the exact float ``value``,
      ``converged``, ``method``, ``periods``, ``stable``, ``message``;
    * ``C/<param>=<value>/...``: the point's orbit as logged by :func:`record_orbit`
      (only the signals in ``outputs``), on ``sim_time`` from the orbit's ``t0``.

    The parameter timeline is a duration timeline named after the parameter
    (rerun timelines are integers): the value ``v`` is stored as ``v`` "seconds",
    i.e. ``round(v * 1e9)`` ns, so the viewer's axis reads the value; there is also
    a sequence timeline ``<param>_index`` (the point's index). Exact values are the
    ``value`` column of ``C/points``.

    Parameters
    ----------
    results : sequence of SweepResult
        One per curve (``pwsys.analysis.sweep.sweep``).
    model : model from ``pwsys.load``
        The swept model: each point's orbit is simulated again, one stored period
        from its ``t0``, ``x0`` and ``mode0`` (no steady state is searched again).
    path_or_recorder : path-like, RerunRecorder or None
        A new ``.rrd`` file (finalised before returning), an open recorder, or
        None with ``spawn=True`` (viewer only).
    outputs : sequence of str, optional
        Signals for the response curves and the orbits (default: every signal
        with statistics; orbits then log every signal).
    orbits : bool or int
        Log every converged point's orbit (``True``), none (``False``), or at most
        this many, evenly spaced.
    samples : int
        Samples per orbit.
    stats : sequence of str
        Statistics plotted as response curves (of ``max``, ``min``, ``mean``, ``rms``).
    **recorder_kwargs
        Passed to :class:`RerunRecorder` when a path is given.
    """
    if not results:
        raise ValueError("record_sweep needs at least one SweepResult")
    param = results[0].parameter
    # A parameter named like a run timeline would mix the two axes.
    timeline = param if param not in (SIM_TIME, EVENT) else f"parameter_{param}"
    seq_name = f"{timeline}_index"
    curve_labels = _curve_labels(results)
    curves = [_join("/sweep", c) if c else "/sweep" for c in curve_labels]
    signals = list(outputs) if outputs is not None else None
    first = next((p for r in results for p in r.points if p.outputs), None)
    names = signals or (list(first.outputs) if first is not None else [])
    kwargs = dict(recorder_kwargs)
    kwargs.setdefault("recording_name", f"{results[0].model} sweep of {param}")
    if isinstance(path_or_recorder, RerunRecorder):
        root, owned = path_or_recorder, False
    else:
        root = RerunRecorder(path_or_recorder, close_on_end=False, blueprint=False, **kwargs)
        owned = True
    rec = root.stream
    orbit_paths: dict[str, list[str]] = {n: [] for n in names}
    mode_paths: list[str] = []
    try:
        for res, cpath, clabel in zip(results, curves, curve_labels, strict=True):
            tag = f" ({clabel})" if clabel else ""
            vals = res.values
            if vals.size == 0:
                continue
            index = [rr.TimeColumn(seq_name, sequence=np.arange(len(vals)))]
            if np.all(np.abs(vals) < 9e9):  # int64 nanoseconds hold |v| < 9.2e9 "seconds"
                index.insert(0, rr.TimeColumn(timeline, duration=_ns(vals)))
            for n in names:
                for st in stats:
                    rec.send_columns(_join(cpath, "response", n, st), indexes=index,
                                     columns=rr.Scalars.columns(scalars=res.metric(n, st)))
                    rec.log(_join(cpath, "response", n, st),
                            rr.SeriesLines(names=[f"{with_unit(n, res.units)} {st}{tag}"]),
                            static=True)
            tpp = np.array([p.transitions_per_period for p in res.points], dtype=float)
            rec.send_columns(_join(cpath, "response", "transitions_per_period"), indexes=index,
                             columns=rr.Scalars.columns(scalars=tpp))
            modes = sorted({m for p in res.points for m in p.mode_fraction})
            for m in modes:
                frac = np.array([p.mode_fraction.get(m, np.nan) for p in res.points])
                rec.send_columns(_join(cpath, "response", "mode_fraction", m), indexes=index,
                                 columns=rr.Scalars.columns(scalars=frac))
            rec.send_columns(_join(cpath, "points"), indexes=index, columns=_any_columns(
                value=vals.astype(float),
                converged=np.array([p.converged for p in res.points]),
                method=[p.method for p in res.points],
                periods=pa.array([p.periods for p in res.points], type=pa.int64()),
                stable=pa.array([p.stable for p in res.points], type=pa.bool_()),
                message=[p.message for p in res.points]))
            fixed = {f"fixed.{k}": str(v) for k, v in res.fixed.items()}
            rec.log(cpath, _any(parameter=param, model=res.model, **fixed), static=True)
            if orbits is False:
                continue
            ok = [i for i, p in enumerate(res.points) if p.converged]
            if orbits is not True and len(ok) > int(orbits):
                pick = np.unique(np.linspace(0, len(ok) - 1, int(orbits)).round().astype(int))
                ok = [ok[i] for i in pick]
            labels = _labels(param, vals.tolist())
            for i in ok:
                point = res.points[i]
                try:
                    nm = numeric_model(model, {**res.fixed, param: float(point.value)})
                except PwsysError:
                    continue
                ppath = _join(cpath, labels[i])
                _log_period(root, root.child(ppath, signals=signals), nm, point, samples)
                mode_paths.append(_join(ppath, "mode"))
                for n in names:
                    orbit_paths[n].append(_join(ppath, _group(nm, n), n))
        bp = _sweep_blueprint(param, timeline, names, curves, orbit_paths, mode_paths)
        rec.send_blueprint(bp, make_active=True, make_default=True)
    finally:
        if owned:
            root.close()


def _sweep_blueprint(param: str, timeline: str, names: Sequence[str], curves: Sequence[str],
                     orbit_paths: Mapping[str, Sequence[str]],
                     mode_paths: Sequence[str]) -> rrb.Blueprint:
    """Tab 1: response curves (parameter timeline); tab 2: orbits (``sim_time``)."""
    views = [rrb.TimeSeriesView(name=f"{n} vs {param}",
                                contents=[_join(c, "response", n) + "/**" for c in curves])
             for n in names]
    views.append(rrb.TimeSeriesView(
        name="transitions per period",
        contents=[_join(c, "response", "transitions_per_period") for c in curves]))
    views.append(rrb.TimeSeriesView(
        name="time fraction per mode",
        contents=[_join(c, "response", "mode_fraction") + "/**" for c in curves]))
    response = rrb.Vertical(*views, name=f"response vs {param}")
    tabs: list[rrb.Container] = [response]
    views = [rrb.TimeSeriesView(name=f"{n} orbits", contents=list(paths))
             for n, paths in orbit_paths.items() if paths]
    if views:
        views.append(rrb.StateTimelineView(name="modes", contents=list(mode_paths)))
        tabs.append(rrb.Vertical(*views, name="orbits (timeline sim_time)"))
    return rrb.Blueprint(rrb.Tabs(*tabs), rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="expanded", timeline=timeline))
