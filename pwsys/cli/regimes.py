"""``pwsys regimes``: a map of the steady-state regimes in two parameters."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ..analysis.continuation import SPECIAL_TYPES
from ..analysis.regimes import regimes
from ..analysis.tracking import track
from ..core.options import N_MAX, TOL
from ..outputs.export import with_unit, write_json
from ..outputs.progress import CountBar
from ..spec import load
from .common import (
    EXIT_OK,
    add_starts,
    fail,
    human,
    model_command,
    open_output,
    output_problem,
    plot_problem,
    positive,
    unknown_parameter,
)


def add(sub: argparse._SubParsersAction) -> None:
    r = model_command(sub, "regimes", "map of the steady-state regimes over two parameters, "
                      "classified by transition sequence", scan="first parameter (columns)")
    r.add_argument("--num", type=int, default=50, help="values of the first parameter "
                                                       "(default 50)")
    r.add_argument("--param2", required=True, metavar="NAME",
                   help="second parameter (rows)")
    r.add_argument("--range2", nargs=2, type=float, required=True, metavar=("C", "D"),
                   help="its range")
    r.add_argument("--num2", type=int, default=20, help="values of the second parameter "
                                                        "(default 20)")
    r.add_argument("--overlay", choices=SPECIAL_TYPES, nargs="+", metavar="KIND",
                   help="draw the curves of these special points over the map (tracked "
                        "from the first row)")
    r.add_argument("--n-max", type=int, default=N_MAX, metavar="N",
                   help=f"largest period-n orbit at each point (default {N_MAX})")
    r.add_argument("--tol", type=positive, default=TOL,
                   help=f"periodicity tolerance (default {TOL:g})")
    add_starts(r)
    r.add_argument("--workers", type=int, default=1, help="local processes (default 1)")
    r.add_argument("--json", metavar="FILE", help="the map as JSON ('-' for stdout)")
    r.add_argument("--csv", metavar="FILE", help="one row per point ('-' for stdout)")
    r.add_argument("--plot", metavar="FILE.png", help="the map as a picture")


def run(args: argparse.Namespace) -> int:
    problem = output_problem(args.json, args.csv, args.plot, inputs=(args.model,))
    problem = problem or plot_problem(args.plot)
    if problem:
        return fail(problem)
    if min(args.num, args.num2, args.workers, args.n_max) < 1:
        return fail("pwsys: --num, --num2, --workers and --n-max must be at least 1")
    model = load(args.model)
    unknown_parameter(model, args.param)
    unknown_parameter(model, args.param2)
    fixed = dict(args.param_values)
    values = np.linspace(args.range[0], args.range[1], args.num)
    values2 = np.linspace(args.range2[0], args.range2[1], args.num2)
    bar = CountBar(len(values) * len(values2), "regimes")
    result = regimes(model, args.param, values, args.param2, values2, params=fixed,
                     workers=args.workers, n_max=args.n_max, tol=args.tol,
                     starts=args.starts, progress=lambda d, t: bar.update(d, t))
    curves = []
    for kind in args.overlay or ():
        lo, hi = sorted(args.range)
        curves.append(track(model, kind, args.param, lo, hi, args.param2, values2,
                            params=fixed, n_max=args.n_max, tol=args.tol))
    out = human(args)
    counts = np.bincount(result.grid.ravel(), minlength=len(result.regimes))
    print(f"{model.name}: {result.grid.size} steady states in ({args.param}, "
          f"{args.param2}), {len(result.regimes)} regimes", file=out)
    for reg, n in zip(result.regimes, counts.tolist(), strict=True):
        print(f"  {reg.id:>3}  {n:>7} points  {reg.label}", file=out)
    if args.json:
        doc = result.as_dict()
        doc["curves"] = [c.as_dict() for c in curves]
        with open_output(args.json) as fh:
            write_json(doc, fh)
    if args.csv:
        import csv

        with open_output(args.csv) as fh:
            w = csv.writer(fh)
            w.writerow([with_unit(args.param, result.units),
                        with_unit(args.param2, result.units), "regime", "label", "stable",
                        "transitions_per_period"])
            for i, q in enumerate(result.values2):
                for j, v in enumerate(result.values):
                    reg = result.regimes[int(result.grid[i, j])]
                    w.writerow([repr(v), repr(q), reg.id, reg.label,
                                bool(result.stable[i, j]), result.transitions[i, j]])
    if args.plot:
        from ..outputs.plots import plot_regimes

        plot_regimes(result, args.plot, curves)
        print(f"plot written to {args.plot}", file=sys.stderr)
    return EXIT_OK
