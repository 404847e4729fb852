"""What the benchmark ran on: cores, CPU model, Python and library versions."""

from __future__ import annotations

import os
import platform
import subprocess
from datetime import UTC, datetime
from typing import Any


def _cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10,
                             check=False).stdout
    except (OSError, subprocess.SubprocessError):
        out = ""
    for line in out.splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def _version(module: str) -> str:
    try:
        return __import__(module).__version__
    except ImportError:
        return "not installed"


def describe() -> dict[str, Any]:
    """Cores (``nproc`` semantics: the CPUs this process may use), CPU, versions, and when
    (UTC)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 0
    return {"date": datetime.now(UTC).isoformat(timespec="seconds"),
            "cores": cores, "cpu": _cpu_model(), "platform": platform.platform(),
            "python": platform.python_version(),
            **{m: _version(m) for m in ("numpy", "scipy", "numba", "pwsys")}}


def summary(m: dict[str, Any]) -> str:
    when = f" on {m['date']}" if m.get("date") else ""  # (results stored before dates)
    return (f"{m['cores']} cores, {m['cpu']}; Python {m['python']}, numpy {m['numpy']}, "
            f"scipy {m['scipy']}, numba {m['numba']}, pwsys {m['pwsys']}{when}")
