"""Session set-up shared by every test module.

* The numba kernel is compiled (or loaded from numba's disk cache) once, before
  the first test, with :func:`pwsys.warmup`: a few seconds when the cache is
  warm, a minute or two on a fresh machine; afterwards every test, and every
  subprocess or worker a test starts, loads the machine code from the cache.
  ``PWSYS_NO_WARMUP=1`` skips it. Nothing here changes what a test checks.
* Hypothesis keeps no example database (nothing is written into the checkout)
  and has no deadline (kernel timings vary on a loaded machine).

Shared paths and the session's loaded models are in ``helpers.py``; the
independent references in ``reference.py``.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

import pwsys

settings.register_profile(
    "pwsys", database=None, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                           HealthCheck.function_scoped_fixture])
settings.load_profile("pwsys")


def pytest_sessionstart(session: pytest.Session) -> None:  # noqa: ARG001 - pytest's signature
    if os.environ.get("PWSYS_NO_WARMUP"):
        return
    pwsys.warmup()
