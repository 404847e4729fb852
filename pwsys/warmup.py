"""Compile the kernel ahead of first use (``pwsys warmup``, the test suite's set-up).

A cold compile is numba's work, one function at a time under a global lock, so
it uses one core. The analysis layer's compiled parts (orbit statistics,
Newton's step, Floquet multipliers) do not need a run of the kernel to be
compiled: :func:`warmup` has a second process compile them on a synthetic piece
of flow while this one compiles the kernel, and loads them from the disk cache
afterwards (numba writes each function's cache atomically).
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable

# A tiny forced stick-slip model: the kernel's machine code does not depend on the model
# (every model is the same array types), so compiling for it serves every model.
_MODEL = {
    "model": "warmup",
    "parameters": {"k": 1.0, "F": 0.5, "P": 1.0, "w": 1.0},
    "states": {"x": None, "v": None},
    "inputs": {"u": "P*sin(w*t)"},
    "modes": {
        "stick": {"flow": {"x": 0, "v": 0},
                  "transitions": [{"to": "slip", "guard": "u - F", "direction": "rising"}]},
        "slip": {"flow": {"x": "v", "v": "u - F - k*x"},
                 "outputs": {"e": "v**2/2"},
                 "transitions": [{"to": "stick", "guard": "v", "direction": "falling",
                                  "reset": {"v": 0}}]},
    },
    "outputs": {"e": "0*x"},
    "initial": {"mode": "stick"},
}

PARTS = ("simulate", "steady", "all")


def warmup(part: str = "all", processes: int = 2,
           progress: Callable[[str], None] | None = None) -> float:
    """Compile (or load from numba's disk cache) the kernel's entry points.

    Parameters
    ----------
    part : {"simulate", "steady", "all"}
        ``"simulate"``: what :func:`pwsys.simulate` needs; ``"steady"``: also the
        period map, Newton and orbit statistics of :func:`pwsys.steady_state`;
        ``"all"``: also a sweep (the same parts, through the sweep's driver).
    processes : int
        With 2 (and ``part`` not ``"simulate"``), a second Python process compiles the
        analysis layer's parts meanwhile if they are not on disk yet (a cold compile
        takes about a third less time on two cores); 1: all in this process.
    progress : callable, optional
        ``progress(stage)`` as each stage starts.

    Returns
    -------
    float
        Seconds spent (a few seconds when everything is already on disk).
    """
    if part not in PARTS:
        raise ValueError(f"part must be one of {', '.join(PARTS)}, not {part!r}")
    from .analysis.steady import steady_state
    from .analysis.sweep import sweep
    from .core import simulate
    from .spec import build

    say = progress or (lambda stage: None)
    t = time.perf_counter()
    helper = None
    if part != "simulate" and processes > 1 and not _on_disk():
        helper = subprocess.Popen(
            # -P: the installed pwsys, not a source tree in the working directory
            [sys.executable, "-P", "-c", "from pwsys.warmup import statistics; statistics()"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        model = build(_MODEL, "<warmup>")
        say("the event engine" + (" (the statistics in a second process)" if helper else ""))
        simulate(model, 10.0, dt_out=0.1, sensitivity=part != "simulate")
        if helper is not None:
            helper.wait()  # (if it failed, what it had to compile is compiled here)
            helper = None
        if part in ("steady", "all"):
            say("the steady-state search")
            steady_state(model)
        if part == "all":
            say("the sweep")
            sweep(model, "w", [0.9, 1.0])
    finally:
        if helper is not None:  # interrupted
            helper.kill()
            helper.wait()
    return time.perf_counter() - t


def _on_disk() -> bool:
    """Whether numba's disk cache already holds the orbit statistics for their current
    source (then there is nothing for a second process to do). Read through numba's
    private cache API: any failure reads as "not on disk"."""
    from .analysis.stats import orbit_stats

    try:
        return bool(orbit_stats._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 - another numba version: compile in parallel
        return False


def statistics() -> None:
    """Compile the analysis layer's compiled parts without running the kernel: orbit
    statistics and guard extrema of a synthetic piece of flow, the active states, Newton's
    step and the Floquet multipliers of a synthetic Jacobian (the argument types of the
    real calls, so that those load what is compiled here)."""
    import numpy as np

    from .analysis.shooting import (
        PeriodImage,
        active_states,
        floquet,
        moving_states,
        newton_step,
        residual,
    )
    from .analysis.stats import guard_extrema, segment_stats
    from .core.numeric import numeric_model
    from .spec import build

    model = numeric_model(build(_MODEL, "<warmup>"))
    st = model.structure
    n, N = st.n, st.N
    T = model.forcing_period()
    slip = st.mode_index("slip")
    seg_t = np.array([[0.0, 0.5 * T], [0.5 * T, T]])
    seg_mode = np.array([slip, slip], dtype=np.int64)
    z = model.augment(0.0, np.array([0.1, 0.2]))
    seg_z = np.array([z, model.augment(0.5 * T, np.array([0.1, 0.2]))])
    segment_stats(model, seg_t, seg_mode, seg_z, 0.0, T)
    guard_extrema(model, seg_t, seg_mode, seg_z, 0.0, T)
    J = np.eye(n)
    x = np.array([0.1, 0.2])
    act = active_states(moving_states(model), st.cyclic, seg_mode, np.zeros((1, N)),
                        np.zeros((1, N)), n)
    newton_step(J, x, x + 0.1, act, st.cyclic, np.empty(n))
    residual(x, PeriodImage(x + 0.1, slip, J, act))
    floquet(J, act)
