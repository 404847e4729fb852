"""Session set-up: compile the numba kernel once, before the first test, if it is not cached.

On a fresh install (CI) numba compiles the kernel the first time it is used.
Compiling every entry point in one go here (``pwsys warmup``, about 2.5 min
on a loaded 2-core machine) is cheaper than letting the first tests of each
entry point compile them one by one; afterwards every test, and every
subprocess a test starts, loads the machine code from numba's on-disk cache.
Nothing here changes what a test checks. ``PWSYS_NO_WARMUP=1`` skips it.
"""

from __future__ import annotations

import os


def pytest_sessionstart(session) -> None:  # noqa: ARG001 - pytest's hook signature
    if os.environ.get("PWSYS_NO_WARMUP"):
        return
    from pwsys.core.compiled import cache_is_warm

    if not cache_is_warm():
        from pwsys.cli import main

        main(["warmup"])
