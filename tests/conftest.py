"""Session set-up shared by every test module.

* The tests run in three processes (pytest-xdist, ``-n 3`` in ``pyproject.toml``;
  ``-n 0`` for one). The numba kernel is compiled (or loaded from numba's disk cache)
  once, before the test processes start, with :func:`pwsys.warmup`: a few seconds when
  the cache is warm, a minute or two on a fresh machine; afterwards every test
  process, and every subprocess or worker a test starts, loads the machine code from
  the cache.
  ``PWSYS_NO_WARMUP=1`` skips it. Nothing here changes what a test checks.
* Hypothesis keeps no example database and its other files go to the system's
  temporary directory (nothing is written into the checkout); it has no
  deadline (kernel timings vary on a loaded machine).

Shared paths and the session's loaded models are in ``helpers.py``; the
independent references in ``reference.py``.
"""

from __future__ import annotations

import logging
import os
import sys
import tempfile
from pathlib import Path

import pytest
from helpers import SESSION
from hypothesis import HealthCheck, settings
from hypothesis.configuration import set_hypothesis_home_dir

import pwsys

# Hypothesis keeps a cache of the constants it finds in the code under ``.hypothesis`` of
# the working directory: outside the checkout instead.
set_hypothesis_home_dir(Path(tempfile.gettempdir()) / "pwsys-tests-hypothesis")
settings.register_profile(
    "pwsys", database=None, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                           HealthCheck.function_scoped_fixture])
settings.load_profile("pwsys")


class _Notices(logging.Handler):
    """Counts the ``pwsys`` logger's compile notices, and shows them on standard error."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.count = 0

    def emit(self, record: logging.LogRecord) -> None:
        if "compiling" in record.getMessage():
            self.count += 1
        sys.stderr.write(record.getMessage() + "\n")


def pytest_sessionstart(session: pytest.Session) -> None:
    if os.environ.get("PWSYS_NO_WARMUP"):
        return
    notices = _Notices()
    logging.getLogger("pwsys").addHandler(notices)
    try:
        pwsys.warmup()
    finally:
        logging.getLogger("pwsys").removeHandler(notices)
    SESSION["warmed_up"] = True
    SESSION["compiled_at_start"] = notices.count > 0


@pytest.fixture(scope="session")
def dask_cluster():
    """One Dask LocalCluster (two worker processes) per test process for the tests that
    need one: its workers start and load the kernel once."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        yield cluster
