"""Wall-clock timing: repeated runs, median and range, a time budget per measurement."""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any


@dataclass
class Timing:
    """Wall times (s) of repeated runs of one piece of work."""

    times: list[float] = field(default_factory=list)

    @property
    def n(self) -> int:
        return len(self.times)

    @property
    def median(self) -> float:
        return statistics.median(self.times) if self.times else float("nan")

    @property
    def min(self) -> float:
        return min(self.times) if self.times else float("nan")

    @property
    def max(self) -> float:
        return max(self.times) if self.times else float("nan")

    def scaled(self, factor: float) -> Timing:
        """The same runs with every time multiplied (per point -> per sweep)."""
        return Timing([t * factor for t in self.times])

    def as_dict(self) -> dict[str, Any]:
        return {"median": self.median, "min": self.min, "max": self.max, "n": self.n,
                "times": list(self.times)}


def timed(fn: Callable[[], Any], repeat: int, budget: float = float("inf"),
          warmup: bool = True) -> tuple[Timing, Any]:
    """Run ``fn`` ``repeat`` times (after one untimed warm-up run) and time each run.

    Stops early, after at least one timed run, once the timed runs have used
    ``budget`` seconds; the number of runs actually made is ``Timing.n``.
    Returns the timing and the result of the last run.
    """
    result = fn() if warmup else None
    timing = Timing()
    spent = 0.0
    for _ in range(max(repeat, 1)):
        t = time.perf_counter()
        result = fn()
        dt = time.perf_counter() - t
        timing.times.append(dt)
        spent += dt
        if spent + dt > budget:  # another run would overrun the budget
            break
    return timing, result


def progress(message: str) -> None:
    """Progress goes to stderr so that stdout carries only the tables."""
    print(f"[bench] {message}", file=sys.stderr, flush=True)
