"""Compile the kernel ahead of first use (``pwsys warmup``, the test suite's set-up)."""

from __future__ import annotations

import time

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


def warmup(part: str = "all") -> float:
    """Compile (or load from numba's disk cache) the kernel's entry points.

    Parameters
    ----------
    part : {"simulate", "steady", "all"}
        ``"simulate"``: what :func:`pwsys.simulate` needs; ``"steady"``: also the
        period map, Newton and orbit statistics of :func:`pwsys.steady_state`;
        ``"all"``: also a sweep (the same parts, through the sweep's driver).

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

    t = time.perf_counter()
    model = build(_MODEL, "<warmup>")
    simulate(model, 10.0, dt_out=0.1, sensitivity=part != "simulate")
    if part in ("steady", "all"):
        steady_state(model)
    if part == "all":
        sweep(model, "w", [0.9, 1.0])
    return time.perf_counter() - t
