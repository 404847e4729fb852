"""Keep BLAS single-threaded while pwsys computes.

Every matrix here is tiny (a few states): threaded BLAS brings no speed, and on
a loaded machine its spinning threads slow runs down tens of times. The limit
applies only inside pwsys calls; the caller's own BLAS settings are restored.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

_controller: Any = None
_depth = 0  # nesting of single_threaded_blas in this process: only the outermost sets it


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Context in which BLAS libraries use one thread.

    Nested uses cost nothing (a sweep's chunk enters it once, and each of its
    steady states and runs again): setting and restoring the limit through
    threadpoolctl takes about 0.1 ms, more than a short run.
    """
    global _controller, _depth
    if _depth:
        _depth += 1
        try:
            yield
        finally:
            _depth -= 1
        return
    if _controller is None:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # pragma: no cover - threadpoolctl is a dependency
            yield
            return
        _controller = ThreadpoolController()
    with _controller.limit(limits=1, user_api="blas"):
        _depth += 1
        try:
            yield
        finally:
            _depth -= 1
