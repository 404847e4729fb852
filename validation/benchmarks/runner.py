"""Entry point of the benchmark suite: run the work items, print the tables, write JSON.

Exit codes: 0 the accuracy check passed, 1 it failed, 2 bad arguments or an
unwritable ``--json`` path.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pwsys

from . import coldstart, machine, readme, report, work
from .timing import progress

DEFAULT_JSON = "validation-report/bench.json"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m validation.benchmarks",
        description="pwsys against solve_ivp with events and the tanh-smoothed model: one "
                    "steady state, a 200-point sweep, scaling, accuracy (tables on stdout, "
                    "progress on stderr).")
    p.add_argument("--quick", action="store_true",
                   help="a smoke run in well under a minute (fewer repeats and points)")
    p.add_argument("--json", default=DEFAULT_JSON, metavar="PATH",
                   help=f"where the results go as JSON (default {DEFAULT_JSON}; '-' for "
                        "stdout, then the tables go to stderr)")
    p.add_argument("--full-rk45", action="store_true",
                   help="run the whole RK45 steady state of the smoothed model at 7 Hz once "
                        "instead of estimating it from timed periods (about a minute)")
    p.add_argument("--readme", metavar="README.md",
                   help="also put the tables into this file, between the markers "
                        f"'{readme.BEGIN}' and '{readme.END}'")
    return p


def _clean(obj: Any) -> Any:
    """JSON-ready: numpy scalars to floats, non-finite numbers to null."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, str):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def run(settings: work.Settings, command: str) -> dict[str, Any]:
    """All work items; the report as a dict (also the JSON document)."""
    b = work.Bench(settings)
    progress("loading (or compiling) the kernel: pwsys.warmup()")
    warm = pwsys.warmup()
    progress(f"kernel ready in {warm:.1f} s")
    single = work.single(b)
    sw = work.sweep_work(b, single)
    sc = work.scaling(b, sw)
    acc = work.accuracy_work(b, single, sw)
    sim = work.simulate_work(b)
    comp = None
    if settings.compile_timing:
        progress("kernel start-up in fresh processes (cold, warm start)")
        comp = coldstart.cold_and_warm()
    sw = {k: v for k, v in sw.items() if k != "pwsys_compiled"}  # the SweepResult object
    return {"command": command, "machine": machine.describe(),
            "settings": settings.__dict__ | {"scaling_points": list(settings.scaling_points),
                                              "workers": list(settings.workers)},
            "single": single, "sweep": sw, "scaling": sc, "compile": comp, "accuracy": acc,
            "simulate": sim,
            "warmup": warm, "passed": acc["passed"], "wall_time": b.elapsed()}


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.json != "-":
        parent = Path(args.json).resolve().parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            print(f"bench: cannot create '{parent}': {exc}", file=sys.stderr)
            return 2
        if not os.access(parent, os.W_OK) or Path(args.json).is_dir():
            print(f"bench: cannot write '{args.json}'", file=sys.stderr)
            return 2
    if args.readme:
        try:
            readme.check(args.readme)
        except (OSError, ValueError) as exc:
            print(f"bench: --readme: {exc}", file=sys.stderr)
            return 2
    base = work.QUICK if args.quick else work.FULL
    settings = work.Settings(**{**base.__dict__, "full_rk45": args.full_rk45})
    command = "python -m validation.benchmarks" + (" --quick" if args.quick else "") + (
        " --full-rk45" if args.full_rk45 else "")
    t = time.perf_counter()
    rep = _clean(run(settings, command))
    rep["wall_time"] = time.perf_counter() - t
    text = report.render(rep)
    doc = json.dumps(rep, indent=1, allow_nan=False)
    if args.json == "-":
        sys.stderr.write(text)
        sys.stdout.write(doc + "\n")
    else:
        tmp = Path(args.json).with_suffix(".tmp")
        tmp.write_text(doc + "\n", encoding="utf-8")
        tmp.replace(args.json)
        sys.stdout.write(text)
        progress(f"results written to {args.json}")
    if args.readme:
        try:
            readme.update(args.readme, text)
        except (OSError, ValueError) as exc:
            print(f"bench: --readme: {exc}", file=sys.stderr)
            return 2
        progress(f"tables written to {args.readme}")
    return 0 if rep["passed"] else 1
