"""Profile the numpy reference path on the driveline sweep and print the hot spots.

Run from the repository root::

    python -m validation.benchmarks.profile_numpy [--num 200] [--top 25] [--html out.html]

Runs ``sweep(text, file, "f", linspace(1, 40, num), engine="numpy")`` once as a
warm-up and once under pyinstrument, then prints the total time, the
functions with the most *self* time (where the time is actually spent) and
pyinstrument's call tree.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from pwsys.analysis.sweep import sweep

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "driveline.yaml"


def _self_times(frame, acc: dict[str, list[float]]) -> None:
    """Accumulate self time and call-tree time per function (pyinstrument frames)."""
    real = [c for c in frame.children if c.file_path]  # skip pyinstrument's "[self]" frames
    key = f"{frame.function} ({Path(frame.file_path or '?').name}:{frame.line_no})"
    entry = acc.setdefault(key, [0.0, 0.0])
    entry[0] += frame.time - sum(c.time for c in real)
    entry[1] += frame.time
    for child in real:
        _self_times(child, acc)


def main() -> None:
    from pyinstrument import Profiler

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num", type=int, default=200)
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--html", type=str, default=None, help="also write pyinstrument's HTML here")
    args = ap.parse_args()
    text = MODEL.read_text(encoding="utf-8")
    values = np.linspace(1.0, 40.0, args.num)
    sweep(text, str(MODEL), "f", values[:10], engine="numpy")  # warm-up: imports, caches
    t = time.perf_counter()
    sweep(text, str(MODEL), "f", values, engine="numpy")
    plain = time.perf_counter() - t
    prof = Profiler(interval=0.0005)
    prof.start()
    sweep(text, str(MODEL), "f", values, engine="numpy")
    prof.stop()
    session = prof.last_session
    print(f"sweep of {args.num} points (engine=numpy): {plain:.3f} s unprofiled, "
          f"{session.duration:.3f} s profiled")
    acc: dict[str, list[float]] = {}
    root = session.root_frame()
    if root is not None:
        _self_times(root, acc)
    total = session.duration
    print(f"\ntop {args.top} by self time:")
    for key, (self_t, _) in sorted(acc.items(), key=lambda kv: -kv[1][0])[: args.top]:
        print(f"  {self_t:7.3f} s {100 * self_t / total:5.1f}%  {key}")
    print(prof.output_text(unicode=False, color=False, show_all=False))
    if args.html:
        Path(args.html).write_text(prof.output_html(), encoding="utf-8")


if __name__ == "__main__":
    main()
