"""Benchmark: the cost of streaming a run to rerun (``--rerun``), 20 s driveline at 7 Hz.

Run from the repository root::

    python -m validation.benchmarks.rerun_overhead [--repeat 5] [--t-end 20] [--f 7]

Times ``simulate(..., dt_out=1e-3)`` without an observer and with a
:class:`~pwsys.outputs.rerun_sink.RerunRecorder` writing an ``.rrd`` file, in this
process, alternating the two after one warm-up run of each. The timed recorder run
includes creating the recording, the simulation and finalising the file (footer),
i.e. everything ``--rerun FILE.rrd`` adds except ``import rerun``, which is timed
separately in a fresh interpreter; ``--end-to-end N`` also times whole fresh
interpreters (import, load, simulate, record) as the CLI would run. Prints medians,
min-max and the ratio of the medians (target: at most 2). Not a timed test:
nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pwsys
from pwsys.outputs.rerun_sink import RerunRecorder

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "driveline.yaml"


def _import_time() -> float:
    """Seconds ``import rerun`` takes in a fresh interpreter (median of 3)."""
    code = "import time; t = time.perf_counter(); import rerun; print(time.perf_counter() - t)"
    runs = [float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                 check=True).stdout) for _ in range(3)]
    return statistics.median(runs)


_SCRIPT = """
import sys
import pwsys
model = pwsys.load(sys.argv[1])
observer = None
if sys.argv[2] != "-":
    from pwsys.outputs.rerun_sink import RerunRecorder
    observer = RerunRecorder(sys.argv[2])
pwsys.simulate(model, float(sys.argv[3]), params={"f": float(sys.argv[4])},
               dt_out=float(sys.argv[5]), observer=observer)
"""


def _end_to_end(path: Path | None, args: argparse.Namespace) -> float:
    """Wall time of a fresh interpreter that loads the model and runs it (like the CLI)."""
    cmd = [sys.executable, "-c", _SCRIPT, str(MODEL), str(path) if path else "-",
           str(args.t_end), str(args.f), str(args.dt_out)]
    t = time.perf_counter()
    subprocess.run(cmd, check=True)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--f", type=float, default=7.0)
    ap.add_argument("--dt-out", type=float, default=1e-3)
    ap.add_argument("--end-to-end", type=int, default=3, metavar="N",
                    help="also time N fresh-interpreter runs each way (0: skip)")
    args = ap.parse_args()
    hybrid = pwsys.load(MODEL).numeric({"f": args.f})
    plain: list[float] = []
    recorded: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.rrd"

        def without() -> float:
            t = time.perf_counter()
            pwsys.simulate(hybrid, args.t_end, dt_out=args.dt_out)
            return time.perf_counter() - t

        def with_rerun() -> float:
            t = time.perf_counter()
            rec = RerunRecorder(path, parameters={"f": args.f})
            pwsys.simulate(hybrid, args.t_end, dt_out=args.dt_out, observer=rec)
            return time.perf_counter() - t  # on_end has finalised the file

        without()
        with_rerun()  # warm-up: caches, rerun's native side
        for _ in range(args.repeat):
            plain.append(without())
            recorded.append(with_rerun())
        size = path.stat().st_size
        run = pwsys.simulate(hybrid, args.t_end, dt_out=args.dt_out)
    m0, m1 = statistics.median(plain), statistics.median(recorded)
    print(f"driveline, f={args.f:g} Hz, t_end={args.t_end:g} s, dt_out={args.dt_out:g}: "
          f"{len(run.t)} samples, {len(run.transitions)} transitions, "
          f"{len(run.state_names) + len(run.output_names) + len(hybrid.input_names)} series")
    print(f"  without rerun: median {m0:.3f} s (min {min(plain):.3f}, max {max(plain):.3f}, "
          f"n={args.repeat})")
    print(f"  with rerun:    median {m1:.3f} s (min {min(recorded):.3f}, "
          f"max {max(recorded):.3f}, n={args.repeat}); file {size / 1e6:.2f} MB")
    print(f"  ratio (medians): {m1 / m0:.2f} (target <= 2); "
          f"recorder cost {1e3 * (m1 - m0):.0f} ms per run")
    print(f"  import rerun (once per process, fresh interpreter): {_import_time():.3f} s")
    if args.end_to_end > 0:
        with tempfile.TemporaryDirectory() as tmp:
            a, b = [], []
            for _ in range(args.end_to_end):
                a.append(_end_to_end(None, args))
                b.append(_end_to_end(Path(tmp) / "run.rrd", args))
        e0, e1 = statistics.median(a), statistics.median(b)
        print(f"  end to end (fresh interpreter: import, load, simulate[, record]): "
              f"median {e0:.2f} s without, {e1:.2f} s with rerun, ratio {e1 / e0:.2f} "
              f"(n={args.end_to_end})")


if __name__ == "__main__":
    main()
