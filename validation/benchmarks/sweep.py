"""Benchmark: the 200-frequency steady-state sweep of the driveline, 1-40 Hz (Table 1).

Run from the repository root::

    python -m validation.benchmarks.sweep [--repeat 5] [--num 200] [--workers 1]

Prints the median, min and max wall time over the repetitions (all in this
process, after one warm-up run), the time per frequency point, and, as a
baseline measured in the same process, one steady state found by plain
period-by-period integration (no Newton), so the ratio says what shooting
and continuation buy. Not a timed test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

import pwsys

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "driveline.yaml"


def plain_steady_state(model: pwsys.CompiledModel, f: float, tol: float = 1e-10,
                       max_periods: int = 2000) -> int:
    """Periods of plain integration until the stroboscopic state repeats to ``tol``."""
    hm = model.numeric({"f": f})
    T = hm.forcing_period()
    t0 = hm.structure.t0
    x, m = hm.x0[0].copy(), hm.structure.initial_mode
    act = ~hm.structure.cyclic
    for k in range(1, max_periods + 1):
        run = pwsys.simulate(hm, t0 + T, t0=t0, x0=x, mode=m, t_out=np.array([t0 + T]))
        gap = np.linalg.norm(run.final_state[act] - x[act]) / (1 + np.linalg.norm(x[act]))
        x, m = run.final_state, run.final_mode
        if gap < tol:
            return k
    return max_periods


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--num", type=int, default=200)
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()
    model = pwsys.load(MODEL)
    values = np.linspace(1.0, 40.0, args.num)
    pwsys.sweep(model, "f", values[:10])  # warm-up: imports, caches, the kernel
    times = []
    for _ in range(args.repeat):
        t = time.perf_counter()
        res = pwsys.sweep(model, "f", values, workers=args.workers)
        times.append(time.perf_counter() - t)
    med = statistics.median(times)
    failed = sum(not p.converged for p in res.points)
    print(f"pwsys sweep, {args.num} frequencies 1-40 Hz, workers={args.workers}: median "
          f"{med:.3f} s (min {min(times):.3f}, max {max(times):.3f}, n={args.repeat}); "
          f"{med / args.num * 1e3:.2f} ms per point; {failed} not periodic")
    base = []
    for f in (3.0, 7.0, 12.0, 25.0):
        t = time.perf_counter()
        periods = plain_steady_state(model, f)
        base.append((f, time.perf_counter() - t, periods))
    per_point = statistics.median(b[1] for b in base)
    print("plain integration to steady state (same engine, no shooting): "
          + ", ".join(f"{f:g} Hz {dt * 1e3:.0f} ms ({n} periods)" for f, dt, n in base))
    print(f"ratio plain / pwsys per point: {per_point / (med / args.num):.1f}x")


if __name__ == "__main__":
    main()
