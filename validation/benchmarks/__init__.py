"""Benchmarks: pwsys against what users would otherwise write, on the same work.

Run from the repository root (``pwsys bench`` does the same)::

    python -m validation.benchmarks [--quick] [--json validation-report/bench.json]

Compared, in one process: the driveline written by hand for ``solve_ivp`` with
event functions and restarts (:mod:`.plain`), the tanh-smoothed model with
``solve_ivp`` RK45 and LSODA (:mod:`.smoothed`, and pwsys's own smooth path),
and pwsys (its one exact engine, the compiled numba kernel). Work items and the
accuracy check: :mod:`.work`, :mod:`.accuracy`; tables: :mod:`.report`. The older
single-purpose scripts :mod:`.sweep` and :mod:`.rerun_overhead` stay runnable on
their own.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """:func:`validation.benchmarks.runner.main`, imported on call: importing this package
    (e.g. to run ``python -m validation.benchmarks.coldstart``, whose import time of pwsys
    is measured) must not import pwsys."""
    from .runner import main as run

    return run(argv)
