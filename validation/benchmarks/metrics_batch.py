"""Benchmark: orbit metrics of a sweep's chunks, per item against batched.

Run from the repository root::

    python -m validation.benchmarks.metrics_batch [--repeat 9] [--num 200] [--chunk 32]

The driveline's steady states at ``np.linspace(1, 40, num)`` Hz are found once
(numpy path; each chunk's points are instances of one ``instantiate_many``
call, as a sweep makes them), and one period of each is simulated for its
segments. Then, after one warm-up round, the statistics of every chunk are
computed per item (``segment_stats`` for each point) and in one call per chunk
(``segment_stats_many``), alternating in this process (and which goes first
alternating too), both under the single-thread BLAS limit that
``steady_state`` holds. Prints, per chunk and for the whole sweep, the min and
median over the repetitions and the ratio of the medians, and the largest
difference between the two results (relative to ``1 + max(|max|, |min|)`` of
the signal). Not a timed test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from pwsys.analysis.metrics import segment_stats, segment_stats_many
from pwsys.analysis.periodic import steady_state
from pwsys.core import simulate
from pwsys.core.threads import single_threaded_blas
from pwsys.spec import load

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "driveline.yaml"


def orbit_chunks(num: int, chunk: int) -> list[list[tuple]]:
    """``(model, segments, t0, t1)`` of one period of every steady state, chunk by chunk."""
    model = load(MODEL)
    values = np.linspace(1.0, 40.0, num)
    chunks = []
    for c in range(0, num, chunk):
        items = []
        for hm in model.instantiate_many([{"f": float(v)} for v in values[c:c + chunk]]):
            orbit = steady_state(hm, engine="numpy")
            t1 = orbit.t0 + orbit.period
            run = simulate(hm, t1, t0=orbit.t0, x0=orbit.x0, mode=orbit.mode0,
                           t_out=np.array([t1]))
            items.append((hm, run.segments, orbit.t0, t1))
        chunks.append(items)
    return chunks


def _per_item(items: list[tuple]) -> list[dict]:
    return [segment_stats(*item) for item in items]


def largest_difference(chunks: list[list[tuple]]) -> float:
    worst = 0.0
    for items in chunks:
        for item, got in zip(items, segment_stats_many(items), strict=True):
            for name, want in segment_stats(*item).items():
                size = 1 + max(abs(want.max), abs(want.min))
                for stat in ("max", "min", "mean", "rms"):
                    worst = max(worst, abs(getattr(got[name], stat) - getattr(want, stat))
                                / size)
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--num", type=int, default=200)
    ap.add_argument("--chunk", type=int, default=32)
    args = ap.parse_args()
    chunks = orbit_chunks(args.num, args.chunk)
    per_item = [[] for _ in chunks]
    batched = [[] for _ in chunks]
    with single_threaded_blas():
        for rep in range(args.repeat + 1):  # the first round is the warm-up
            for k, items in enumerate(chunks):
                # A and B alternate, and which runs first alternates too.
                runs = (_per_item, segment_stats_many) if rep % 2 else (segment_stats_many,
                                                                          _per_item)
                times = {}
                for fn in runs:
                    t = time.perf_counter()
                    fn(items)
                    times[fn] = time.perf_counter() - t
                if rep:
                    per_item[k].append(times[_per_item])
                    batched[k].append(times[segment_stats_many])
        worst = largest_difference(chunks)
    print(f"orbit metrics, driveline, {args.num} frequencies 1-40 Hz in chunks of "
          f"{args.chunk}, {args.repeat} alternating runs (ms: min / median)")
    print(f"{'chunk':>5} {'points':>6} {'per item':>17} {'batched':>17} {'ratio':>6}")
    for k, items in enumerate(chunks):
        a, b = per_item[k], batched[k]
        print(f"{k:>5} {len(items):>6} {1e3 * min(a):>7.2f} / {1e3 * statistics.median(a):>7.2f}"
              f" {1e3 * min(b):>7.2f} / {1e3 * statistics.median(b):>7.2f}"
              f" {statistics.median(a) / statistics.median(b):>6.2f}")
    a = [sum(r) for r in zip(*per_item, strict=True)]
    b = [sum(r) for r in zip(*batched, strict=True)]
    print(f"{'all':>5} {args.num:>6} {1e3 * min(a):>7.2f} / {1e3 * statistics.median(a):>7.2f}"
          f" {1e3 * min(b):>7.2f} / {1e3 * statistics.median(b):>7.2f}"
          f" {statistics.median(a) / statistics.median(b):>6.2f}")
    print(f"largest difference batched - per item: {worst:.2e} of 1 + max(|max|, |min|)")


if __name__ == "__main__":
    main()
