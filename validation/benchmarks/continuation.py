"""Benchmarks of continuation and regime maps (not timed tests): medians, printed.

``python -m validation.benchmarks.continuation [--quick]``:

* a driveline branch over 1-40 Hz (Table 1) with steps small enough for about 1,000
  points, the time per point and for 1,000 points (the aim: 1 s);
* a regime map f 1-40 Hz x Tsf 100-600 N m on 2 workers: 200 x 200 points (the aim:
  15 s on a 2-core machine), or 40 x 40 with ``--quick`` and the time per point.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import pwsys

MODEL = Path(__file__).resolve().parents[2] / "models" / "driveline.yaml"


def _median(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m validation.benchmarks.continuation",
                                description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer repeats, a 40 x 40 map")
    args = p.parse_args(argv)
    model = pwsys.load(MODEL)
    pwsys.warmup()
    pwsys.continuation(model, "f", 5.0, 6.0)  # caches loaded
    repeat = 1 if args.quick else 3
    t_branch, branch = _median(lambda: pwsys.continuation(
        model, "f", 1.0, 40.0, step=0.002, max_step=0.002, max_points=1000), repeat)
    n = len(branch.branches[0].points)
    print(f"driveline branch 1-40 Hz: {n} points, {len(branch.special_points)} special "
          f"points, median {t_branch:.2f} s ({1e3 * t_branch / n:.2f} ms per point; "
          f"{t_branch / n * 1000:.1f} s per 1,000 points; aim 1 s)")
    size = 40 if args.quick else 200
    f = np.linspace(1.0, 40.0, size)
    tsf = np.linspace(100.0, 600.0, size)
    t_map, rmap = _median(lambda: pwsys.regimes(model, "f", f, "Tsf", tsf, workers=2), 1)
    print(f"regime map {size} x {size} (workers=2): {t_map:.1f} s "
          f"({1e3 * t_map / size**2:.2f} ms per point; {t_map / size**2 * 40_000:.0f} s "
          f"for 200 x 200; aim 15 s), {len(rmap.regimes)} regimes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
