"""Session set-up: compile the sweep part of the numba kernel on the second core.

On a fresh install (CI) numba compiles the kernel the first time it is used,
about a minute per entry point. The tests that use it come early, so the
sweep entry point is compiled by a background ``pwsys warmup`` while the
first tests (and the steady-state entry point, compiled in this process) run.
Both write numba's on-disk cache; nothing here changes what a test checks.
"""

from __future__ import annotations

import os
import subprocess
import sys

_WARMUP: subprocess.Popen | None = None


def pytest_sessionstart(session) -> None:  # noqa: ARG001 - pytest's hook signature
    global _WARMUP
    if os.environ.get("PWSYS_NO_WARMUP"):
        return
    from pwsys.core.compiled import cache_is_warm

    if cache_is_warm():
        return
    _WARMUP = subprocess.Popen([sys.executable, "-m", "pwsys", "warmup", "--part", "sweep"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def pytest_sessionfinish(session, exitstatus) -> None:  # noqa: ARG001
    if _WARMUP is not None and _WARMUP.poll() is None:
        _WARMUP.terminate()
        _WARMUP.wait(timeout=30)
