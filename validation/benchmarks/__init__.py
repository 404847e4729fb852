"""Benchmarks: pwsys against what users would otherwise write, on the same work.

Run from the repository root (``pwsys bench`` does the same)::

    python -m validation.benchmarks [--quick] [--json validation-report/bench.json]

Compared, in one process: the driveline written by hand for ``solve_ivp`` with
event functions and restarts (:mod:`.plain`), the tanh-smoothed model with
``solve_ivp`` RK45 and LSODA (:mod:`.smoothed`, and pwsys's own smooth path),
and pwsys's numpy and compiled engines. Work items and the accuracy check:
:mod:`.work`, :mod:`.accuracy`; tables: :mod:`.report`. The older single-purpose
scripts :mod:`.sweep` and :mod:`.rerun_overhead` stay runnable on their own.
"""

from .runner import main

__all__ = ["main"]
