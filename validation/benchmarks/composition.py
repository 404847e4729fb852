"""Benchmark of composed models (not a timed test): a chain of N inertias coupled by
N - 1 clutches, N = 2 ... 8, written as a torsional network.

``python -m validation.benchmarks.composition [--n-max N]`` prints, per N, the time
to load the model (its initial combination composed and compiled: the others are
generated as runs reach them), the first 1 s run (which generates the combinations
it reaches), how many it generated, the median time to simulate 1 s exactly once
they are (the model packed once), and, for the smaller N, the time to generate all
3^(N-1) combinations.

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
parameters:
  J: {{value: 1, positive: true}}
  Tk: {{value: 5, min: 0}}
  Ts: {{value: 5.5, min: 0}}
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
    p.add_argument("--all-up-to", type=int, default=6,
                   help="also generate every reachable combination for N up to this "
                        "(default 6; each N costs about 3.5 times the one before)")
    args = p.parse_args(argv)
    pwsys.simulate(pwsys.load("coupled_clutches"), 0.1)  # the kernel compiled first
    print(f"{'N':>3} {'clutches':>8} {'load s':>7} {'first 1 s run, s':>17} "
          f"{'generated':>9} {'pack ms':>7} {'simulate 1 s, ms':>17} {'transitions':>11} "
          f"{'status':>9} {'all reachable':>13} {'generating all, s':>17}")
    for n in range(2, args.n_max + 1):
        text = chain(n)
        t = time.perf_counter()
        try:
            model = pwsys.loads(text, f"chain{n}.yaml")
        except ModelError as exc:
            print(f"{n:>3} {n - 1:>8}  refused: {str(exc).splitlines()[0]}")
            continue
        load_s = time.perf_counter() - t
        t = time.perf_counter()
        run = pwsys.simulate(model, 1.0)  # generates the combinations the run reaches
        first_s = time.perf_counter() - t
        generated = sum(1 for m in model.spec.modes.values() if not m.unexplored)
        t = time.perf_counter()
        numbers = model.numeric()  # what the run reaches is generated: it never grows
        pack_ms = 1e3 * (time.perf_counter() - t)
        times = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            run = pwsys.simulate(numbers, 1.0)
            times.append(time.perf_counter() - t)
        every, every_s = "", ""
        if n <= args.all_up_to:
            t = time.perf_counter()
            model.explore_all()
            every_s = f"{time.perf_counter() - t:.2f}"
            every = str(len(model.mode_names))
        print(f"{n:>3} {n - 1:>8} {load_s:>7.2f} {first_s:>17.2f} {generated:>9} "
              f"{pack_ms:>7.1f} {1e3 * statistics.median(times):>17.2f} {len(run.transitions):>11} "
              f"{run.status:>9} {every:>13} {every_s:>17}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
