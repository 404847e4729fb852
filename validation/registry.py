"""Checks and the case registry of the validation suite.

A *case* is a small function ``case(fig_path) -> list[Check]`` that computes
something the paper (Duan & Singh, J. Sound Vib. 289 (2006) 657-688) shows,
draws one figure into ``fig_path`` and returns its checks. A *check* compares
one measured number (or a measured sequence) with a threshold fixed in the
case's source, never with a stored result.

Cases register themselves with :func:`register`; the suite runs them in
registration order (the numbering of the issue).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

CaseFunction = Callable[[Path], "list[Check]"]


@dataclass(frozen=True)
class Check:
    """One row of the report: a measured value against a threshold.

    Attributes
    ----------
    metric : str
        What was measured (and on what).
    threshold : str
        The acceptance rule, as printed in the report.
    measured : str
        The measured value, formatted.
    passed : bool
        Whether the rule holds.
    deviation : str
        For a qualitative claim of the paper that the model does not bear out as read
        here: why (documented in docs/validation.md). A failing check with a deviation
        is reported as DEVIATION, not FAIL, and does not fail the suite; if the rule
        comes to hold, it is a PASS like any other.
    """

    metric: str
    threshold: str
    measured: str
    passed: bool
    deviation: str = ""

    @property
    def verdict(self) -> str:
        """``PASS``, ``FAIL`` or ``DEVIATION`` (failing, documented)."""
        if self.passed:
            return "PASS"
        return "DEVIATION" if self.deviation else "FAIL"

    @property
    def failed(self) -> bool:
        """A failure the suite counts (not a documented deviation)."""
        return self.verdict == "FAIL"

    def documented(self, why: str) -> Check:
        """This check, marked as a documented deviation (``why``)."""
        from dataclasses import replace

        return replace(self, deviation=why)


@dataclass(frozen=True)
class Case:
    """A registered validation case."""

    name: str
    number: int
    title: str
    func: CaseFunction

    @property
    def figure(self) -> str:
        """File name of the case's figure inside the output directory."""
        return f"{self.name}.png"

    @property
    def doc(self) -> str:
        """The first paragraph of the case function's docstring."""
        text = (self.func.__doc__ or "").strip()
        return " ".join(text.split("\n\n")[0].split())


CASES: dict[str, Case] = {}


def register(name: str, number: int, title: str) -> Callable[[CaseFunction], CaseFunction]:
    """Decorator: add a case function to :data:`CASES` under ``name``.

    Parameters
    ----------
    name : str
        Key of the case (also the figure's file name stem).
    number : int
        The case's number in the issue (report order).
    title : str
        One line for the progress output.
    """

    def deco(func: CaseFunction) -> CaseFunction:
        if name in CASES:
            raise ValueError(f"validation case {name!r} is registered twice")
        CASES[name] = Case(name=name, number=number, title=title, func=func)
        return func

    return deco


def unregister(name: str) -> None:
    """Remove a case (tests register throw-away cases)."""
    CASES.pop(name, None)


# ---------------------------------------------------------------- formatting
def fmt(value: float | int | str) -> str:
    """A number for the report: integers as such, others with 4 significant digits."""
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, numbers.Integral):
        return str(int(value))
    v = float(value)
    if math.isnan(v) or math.isinf(v):
        return str(v)
    if v == 0.0:
        return "0"
    if v.is_integer() and abs(v) < 1e6:
        return str(int(v))
    if 1e-3 <= abs(v) < 1e5:
        return f"{v:.4g}"
    return f"{v:.3g}"


def fmt_seq(values: Iterable[float | int]) -> str:
    """A short sequence for the report, e.g. ``[0.35, 0.41, 0.55]``."""
    return "[" + ", ".join(fmt(v) for v in values) + "]"


def _finite(value: object) -> bool:
    if isinstance(value, (str, bool)) or not isinstance(value, numbers.Real):
        return False
    return math.isfinite(float(value))


# ------------------------------------------------------------ check helpers
def at_most(metric: str, value: float, limit: float, unit: str = "") -> Check:
    """PASS if ``value <= limit`` (a NaN or infinite value fails)."""
    u = f" {unit}" if unit else ""
    ok = _finite(value) and float(value) <= limit
    return Check(metric, f"<= {fmt(limit)}{u}", fmt(value) + u, ok)


def less_than(metric: str, value: float, limit: float, unit: str = "") -> Check:
    """PASS if ``value < limit``."""
    u = f" {unit}" if unit else ""
    ok = _finite(value) and float(value) < limit
    return Check(metric, f"< {fmt(limit)}{u}", fmt(value) + u, ok)


def at_least(metric: str, value: float, limit: float, unit: str = "") -> Check:
    """PASS if ``value >= limit``."""
    u = f" {unit}" if unit else ""
    ok = _finite(value) and float(value) >= limit
    return Check(metric, f">= {fmt(limit)}{u}", fmt(value) + u, ok)


def greater_than(metric: str, value: float, limit: float, unit: str = "") -> Check:
    """PASS if ``value > limit``."""
    u = f" {unit}" if unit else ""
    ok = _finite(value) and float(value) > limit
    return Check(metric, f"> {fmt(limit)}{u}", fmt(value) + u, ok)


def equal(metric: str, value: float, expected: float) -> Check:
    """PASS if ``value == expected`` exactly (counts, integers)."""
    ok = _finite(value) and float(value) == float(expected)
    return Check(metric, f"= {fmt(expected)}", fmt(value), ok)


def monotone(metric: str, values: Sequence[float], direction: str, strict: bool) -> Check:
    """PASS if ``values`` is (strictly) increasing or decreasing.

    Parameters
    ----------
    direction : {"increasing", "decreasing"}
    strict : bool
        Require strict monotonicity.
    """
    vals = [float(v) for v in values]
    if direction not in ("increasing", "decreasing"):
        raise ValueError(direction)
    pairs = list(zip(vals, vals[1:], strict=False))
    if direction == "increasing":
        ok = all((b > a) if strict else (b >= a) for a, b in pairs)
    else:
        ok = all((b < a) if strict else (b <= a) for a, b in pairs)
    ok = ok and all(_finite(v) for v in vals) and len(vals) >= 2
    rule = {("increasing", True): "strictly increasing",
            ("decreasing", True): "strictly decreasing",
            ("increasing", False): "non-decreasing",
            ("decreasing", False): "non-increasing"}[(direction, strict)]
    return Check(metric, rule, fmt_seq(vals), ok)


def holds(metric: str, ok: bool, measured: str, threshold: str) -> Check:
    """A check whose rule is stated in words (``threshold``) and evaluated by the case."""
    return Check(metric, threshold, measured, bool(ok))


def reported(metric: str, value: float | str, sane: bool = True,
             sanity: str = "finite") -> Check:
    """A measured number reported without a physical threshold (timings, context).

    It passes when the sanity rule (e.g. finite and positive) holds.
    """
    shown = value if isinstance(value, str) else fmt(value)
    ok = bool(sane) and (isinstance(value, str) or _finite(value))
    return Check(metric, f"reported (sanity: {sanity})", shown, ok)
