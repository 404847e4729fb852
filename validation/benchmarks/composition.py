"""Benchmark of composed models (not a timed test): a chain of N inertias coupled by
N - 1 clutches, N = 2 ... 8, written as a torsional network.

``python -m validation.benchmarks.composition [--n-max N]`` prints, per N, the
reachable mode combinations (of 3^(N-1)), the time to compose and compile the model
(symbolic, once per model text), to pack its numbers (every combination's matrices,
once per parameter set) and the median time to simulate 1 s exactly.

The chain: inertias of 1 kg m^2, the first spinning at 2 rad/s and driven by
10 sin(2 pi 5 t) N m, every clutch with a kinetic torque of 5 N m and a static
one of 5.5 N m (CoupledClutches' clutches without their normal-force schedule).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import pwsys
from pwsys.errors import ModelError


def chain(n: int) -> str:
    """The model text of a chain of ``n`` inertias and ``n - 1`` clutches."""
    inertias = ", ".join(f"J{i}: {{inertia: J, speed: {2 if i == 1 else 0}}}"
                         for i in range(1, n + 1))
    clutches = "\n".join(f"    c{i}: {{between: [J{i}, J{i + 1}], kinetic: Tk, static: Ts}}"
                         for i in range(1, n))
    return f"""model: chain{n}
parameters: {{J: {{value: 1, positive: true}}, Tk: 5, Ts: 5.5}}
inputs: {{drive: 10*sin(2*pi*5*t)}}
network:
  inertias: {{{inertias}}}
  torques: {{J1: drive}}
  clutches:
{clutches}
"""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m validation.benchmarks.composition",
                                description=__doc__.splitlines()[0])
    p.add_argument("--n-max", type=int, default=8, help="the longest chain (default 8)")
    p.add_argument("--repeat", type=int, default=5, help="runs per simulation median")
    args = p.parse_args(argv)
    pwsys.simulate(pwsys.load("coupled_clutches"), 0.1)  # the kernel compiled first
    print(f"{'N':>3} {'clutches':>8} {'combinations':>13} {'of 3^(N-1)':>10} "
          f"{'compile s':>10} {'pack ms':>8} {'simulate 1 s, ms':>17} {'transitions':>11} "
          "status")
    for n in range(2, args.n_max + 1):
        text = chain(n)
        t = time.perf_counter()
        try:
            model = pwsys.loads(text, f"chain{n}.yaml")
        except ModelError as exc:
            print(f"{n:>3} {n - 1:>8}  refused: {str(exc).splitlines()[0]}")
            continue
        compile_s = time.perf_counter() - t
        t = time.perf_counter()
        numbers = model.numeric()
        pack_s = time.perf_counter() - t
        times, run = [], None
        for _ in range(args.repeat):
            t = time.perf_counter()
            run = pwsys.simulate(numbers, 1.0)
            times.append(time.perf_counter() - t)
        print(f"{n:>3} {n - 1:>8} {len(model.mode_names):>13} {3 ** (n - 1):>10} "
              f"{compile_s:>10.2f} {1e3 * pack_s:>8.1f} {1e3 * statistics.median(times):>17.2f} "
              f"{len(run.transitions):>11} {run.status}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
