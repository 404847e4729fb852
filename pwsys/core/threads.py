"""Keep BLAS single-threaded while pwsys computes.

Every matrix here is tiny (a few states): threaded BLAS brings no speed, and on
a loaded machine its spinning threads slow runs down tens of times. The limit
applies only inside pwsys calls; the caller's own BLAS settings are restored.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from typing import Any

_controller: Any = None
_lock = threading.Lock()
_depth = 0  # pwsys calls inside the limit in this process, all threads together
_limiter: Any = None  # the limit in force while _depth > 0


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Context in which BLAS libraries use one thread.

    Reference counted over the whole process: the first entry sets the limit,
    the last exit restores the caller's settings, and nested or concurrent
    uses in between cost nothing (a sweep's chunk enters once, and each of
    its steady states and runs again; setting the limit through threadpoolctl
    takes about 0.1 ms, more than a short run).
    """
    global _controller, _depth, _limiter
    with _lock:
        if _depth == 0:
            if _controller is None:
                try:
                    from threadpoolctl import ThreadpoolController
                except ImportError:  # pragma: no cover - threadpoolctl is a dependency
                    _controller = False
                else:
                    _controller = ThreadpoolController()
            if _controller:
                _limiter = _controller.limit(limits=1, user_api="blas")
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0 and _limiter is not None:
                _limiter.restore_original_limits()
                _limiter = None
