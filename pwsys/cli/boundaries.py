"""``pwsys boundaries``: stick-slip boundaries by linear theory."""

from __future__ import annotations

import argparse
import sys

from ..analysis.boundaries import boundaries
from ..core.options import BOUNDARY_SCAN
from ..outputs.export import write_json
from ..spec import load
from .common import (
    EXIT_OK,
    fail,
    family,
    human,
    model_command,
    open_output,
    output_problem,
    plot_problem,
    unknown_mode,
    unknown_parameter,
    vary,
)


def add(sub: argparse._SubParsersAction) -> None:
    b = model_command(sub, "boundaries", "stick-slip boundaries by linear theory",
                      scan="parameter to scan, e.g. f")
    b.add_argument("--mode", help="locked mode (default: the initial mode)")
    b.add_argument("--num", type=int, default=BOUNDARY_SCAN,
                   help=f"scan points before refinement (default {BOUNDARY_SCAN})")
    b.add_argument("--vary", type=vary, metavar="NAME=V1,V2,...",
                   help="a family: the boundaries once per value of a second parameter")
    b.add_argument("--json", metavar="FILE", help="intervals as JSON ('-' for stdout)")
    b.add_argument("--plot", metavar="FILE.png", help="regime plot (Fig 5 style)")


def run(args: argparse.Namespace) -> int:
    problem = output_problem(args.json, args.plot, inputs=(args.model,))
    problem = problem or plot_problem(args.plot)
    if problem:
        return fail(problem)
    if args.num < 2:
        return fail("pwsys: --num must be at least 2")
    model = load(args.model)
    unknown_parameter(model, args.param)
    unknown_mode(model, args.mode)
    lo, hi = args.range
    if not lo < hi:
        return fail("pwsys: --range A B needs A < B")
    results = [boundaries(model, args.param, lo, hi, params=fixed, mode=args.mode,
                          num=args.num) for fixed in family(args)]
    out = human(args)
    for r in results:
        tag = ", ".join(f"{k}={v}" for k, v in r.fixed.items()) or "defaults"
        spans = ", ".join(f"[{a:.6g}, {b:.6g}]" for a, b in r.intervals) or "none"
        print(f"{model.name} ({tag}): mode '{r.mode}' is left for {args.param} in {spans}",
              file=out)
    if args.json:
        if args.vary:
            doc = {"model": model.name, "parameter": args.param, "vary": args.vary[0],
                   "curves": [r.as_dict() for r in results],
                   "intervals": results[0].intervals}
        else:
            doc = results[0].as_dict()
        with open_output(args.json) as fh:
            write_json(doc, fh)
    if args.plot:
        from ..outputs.plots import plot_boundaries

        plot_boundaries(results, args.plot, vary=args.vary[0] if args.vary else None)
        print(f"plot written to {args.plot}", file=sys.stderr)
    return EXIT_OK
