"""Accuracy of d2 max against pwsys's exact value, and the tolerances of the check.

The plain approach's error in d2 max has two sources:

* **Stopping the period iteration.** It stops when ``|x_k - x_{k-1}| <= 1e-6 |x_k|``.
  For a period map contracting at the rate ``rho`` (the largest Floquet
  modulus of the orbit) the start of the last period is off the orbit by
  about ``|x_k - x_{k-1}| / (1 - rho)``, hence at most
  ``1e-6 |x| / (1 - rho)``; d2 max, a state component on that period, by no
  more than that to first order.
* **Integration error** of RK45 at ``rtol 1e-8, atol 1e-10``: taken as ten times
  the local tolerance of d2, ``10 (1e-8 |d2 max| + 1e-10)``, for the global
  error accumulated over the steps of one period and the event location.

So the check accepts ``|d2_plain - d2_pwsys| <= 1e-6 |x| / (1 - rho) + 10 (1e-8
|d2| + 1e-10)`` at every frequency compared, with ``rho`` from pwsys's orbit
(numbers of this run, nothing fixed in advance).

Two pwsys orbits of the same point -- the sweep's, continued from its
neighbours, and ``steady_state``'s from rest -- are both exact up to the shooting
tolerance ``1e-10`` (relative residual ``|P(x) - x| / (1 + |x|)``): they may differ
by twice ``1e-10 (1 + |x|) / (1 - rho)`` plus rounding.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .plain import ATOL, REPEAT_TOL, RTOL

PWSYS_TOL = 1e-10


def plain_tolerance(d2: float, x_active_norm: float, rho: float) -> float:
    """Allowed ``|d2_plain - d2_exact|`` (see the module docstring); inf if rho >= 1."""
    if not rho < 1:
        return float("inf")
    return REPEAT_TOL * x_active_norm / (1 - rho) + 10 * (RTOL * abs(d2) + ATOL)


def orbits_tolerance(d2: float, x_norm: float, rho: float) -> float:
    """Allowed difference of d2 max between two pwsys orbits of one point (sweep, from rest)."""
    if not rho < 1:
        return float("inf")
    return 2 * PWSYS_TOL * (1 + x_norm) / (1 - rho) + 1e-12 * (1 + abs(d2))


def errors(value: float, exact: float) -> dict[str, float]:
    """Absolute and relative error of ``value`` against ``exact``."""
    err = abs(value - exact)
    return {"value": value, "exact": exact, "abs_err": err,
            "rel_err": err / abs(exact) if exact else float("inf")}


def compare(name: str, f: float, value: float, exact: float, tol: float) -> dict[str, Any]:
    """One comparison of the check, with its tolerance and verdict."""
    e = errors(value, exact)
    ok = bool(np.isfinite(value) and e["abs_err"] <= tol)
    return {"what": name, "f": f, **e, "tol": tol, "ok": ok}
