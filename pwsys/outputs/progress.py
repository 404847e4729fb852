"""A progress bar on standard error, as an engine observer."""

from __future__ import annotations

import sys
import time
from typing import IO

from ..core.observer import Observer


class ProgressBar(Observer):
    """Draws ``[#####     ] 50% t=10.0/20 s, 400 transitions`` on a terminal.

    Silent when the stream is not a terminal, and for runs shorter than
    ``delay`` seconds of wall time, so scripts and pipes stay clean.
    """

    def __init__(self, stream: IO[str] | None = None, delay: float = 0.5, width: int = 30):
        self.stream = stream or sys.stderr
        self.delay = delay
        self.width = width
        self.start = time.monotonic()
        self.last = 0.0
        self.count = 0
        self.t0 = 0.0
        self.shown = False
        self.enabled = hasattr(self.stream, "isatty") and self.stream.isatty()

    def on_start(self, model, t0, x0, mode):  # noqa: D102 - see Observer
        self.t0 = t0
        self.start = time.monotonic()

    def on_transition(self, transition):  # noqa: D102
        self.count += 1

    def on_progress(self, t: float, t_end: float) -> None:  # noqa: D102
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self.start < self.delay or now - self.last < 0.1:
            return
        self.last = now
        frac = (t - self.t0) / (t_end - self.t0) if t_end > self.t0 else 1.0
        n = int(frac * self.width)
        self.stream.write(f"\r[{'#' * n}{' ' * (self.width - n)}] {frac:4.0%} "
                          f"t={t:.4g}/{t_end:g} s, {self.count} transitions")
        self.stream.flush()
        self.shown = True

    def on_end(self, trajectory):  # noqa: D102
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


class CountBar:
    """A progress bar over a known number of work items (sweep points).

    Drawn on a terminal only; elsewhere a line every 10% so logs show progress.
    """

    def __init__(self, total: int, label: str, stream: IO[str] | None = None, width: int = 30):
        self.total = max(total, 1)
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self.start = time.monotonic()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.last_decile = -1

    def update(self, done: int, total: int | None = None) -> None:
        """Report ``done`` items finished."""
        total = total or self.total
        frac = min(done / total, 1.0)
        elapsed = time.monotonic() - self.start
        eta = elapsed / frac * (1 - frac) if frac > 0 else float("nan")
        if self.tty:
            n = int(frac * self.width)
            self.stream.write(f"\r{self.label} [{'#' * n}{' ' * (self.width - n)}] "
                              f"{done}/{total}  {elapsed:.1f} s, eta {eta:.1f} s")
            if done >= total:
                self.stream.write("\n")
        else:
            decile = int(frac * 10)
            if decile > self.last_decile:
                self.last_decile = decile
                self.stream.write(f"{self.label}: {done}/{total} ({elapsed:.1f} s)\n")
        self.stream.flush()
