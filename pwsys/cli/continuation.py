"""``pwsys continue``: pseudo-arclength continuation of periodic orbits, with bifurcations."""

from __future__ import annotations

import argparse
import sys

from ..analysis.continuation import MAX_STEP, STEP, continuation
from ..core.options import MAX_EVENTS, N_MAX, TOL
from ..errors import ParameterError
from ..outputs.export import write_json
from ..outputs.progress import CountBar
from ..spec import load
from .common import (
    EXIT_OK,
    EXIT_STOPPED,
    fail,
    human,
    model_command,
    open_output,
    output_problem,
    plot_problem,
    positive,
    unknown_parameter,
)
from .sweep import _default_output


def add(sub: argparse._SubParsersAction) -> None:
    c = model_command(sub, "continue", "continuation of periodic orbits through folds, with "
                      "bifurcations (fold, period doubling, torus, grazing, vanishing "
                      "segment)", scan="parameter to continue in, e.g. f")
    c.add_argument("--start", type=float, metavar="VALUE",
                   help="parameter value to start from (default: A); the attracting steady "
                        "state there starts the branch, followed both ways if inside")
    c.add_argument("--step", type=positive, default=STEP,
                   help=f"first arclength step, as a fraction of the range (default {STEP:g})")
    c.add_argument("--max-step", type=positive, default=MAX_STEP,
                   help=f"largest arclength step (default {MAX_STEP:g})")
    c.add_argument("--max-points", type=int, default=1000, metavar="N",
                   help="bound on the points of the branch (default 1000)")
    c.add_argument("--n-max", type=int, default=N_MAX, metavar="N",
                   help=f"largest period-n of the start orbit (default {N_MAX}); the branch "
                        "keeps its period")
    c.add_argument("--tol", type=positive, default=TOL,
                   help=f"periodicity tolerance of every point (default {TOL:g})")
    c.add_argument("--max-events", type=int, default=MAX_EVENTS, metavar="N",
                   help=f"transitions allowed per period (default {MAX_EVENTS:,})")
    c.add_argument("--outputs", nargs="+", metavar="NAME",
                   help="outputs of the CSV table and the plot (default: one state)")
    c.add_argument("--json", metavar="FILE", help="branches and special points as JSON ('-' "
                                                  "for stdout)")
    c.add_argument("--csv", metavar="FILE", help="the branch as a CSV table ('-' for stdout)")
    c.add_argument("--plot", metavar="FILE.png",
                   help="bifurcation diagram (max of each output; stable solid, unstable "
                        "dashed, special points marked)")


def run(args: argparse.Namespace) -> int:
    problem = output_problem(args.json, args.csv, args.plot, inputs=(args.model,))
    problem = problem or plot_problem(args.plot)
    if problem:
        return fail(problem)
    if min(args.max_points - 1, args.n_max, args.max_events) < 1:
        return fail("pwsys: --max-points must be at least 2, --n-max and --max-events at "
                    "least 1")
    model = load(args.model)
    unknown_parameter(model, args.param)
    outputs = args.outputs or [_default_output(model)]
    signals = model.state_names + model.output_names
    for o in outputs:
        if o not in signals:
            raise ParameterError(f"unknown output '{o}' (have: {', '.join(signals)})")
    lo, hi = sorted(args.range)
    fixed = dict(args.param_values)
    bar = CountBar(1000, "continuation")
    result = continuation(model, args.param, lo, hi, params=fixed, start=args.start,
                          step=args.step, max_step=args.max_step, max_points=args.max_points,
                          n_max=args.n_max, tol=args.tol, max_events=args.max_events,
                          progress=lambda f: bar.update(int(1000 * min(max(f, 0.0), 1.0))))
    bar.update(1000)
    out = human(args)
    for branch in result.branches:
        unstable = sum(p.stable is False for p in branch.points)
        print(f"{model.name}: branch {branch.id}, period-{branch.periods}, "
              f"{len(branch.points)} orbits in {args.param} [{lo:g}, {hi:g}] ({unstable} "
              f"unstable); {branch.message}", file=out)
        for sp in (s for s in result.special_points if s.branch == branch.id):
            mults = ", ".join(f"{complex(*m):.6g}" for m in sp.floquet_multipliers[:3])
            what = f" ({sp.detail})" if sp.detail else ""
            print(f"  {sp.type:>17} at {args.param} = {sp.value:.12g}{what}; multipliers "
                  f"{mults}", file=out)
    branch = result.branches[0]
    if args.json:
        with open_output(args.json) as fh:
            write_json(result.as_dict(), fh)
    if args.csv:
        with open_output(args.csv) as fh:
            _csv(result, outputs, fh)
    if args.plot:
        from ..outputs.plots import plot_branches

        plot_branches(result, outputs, args.plot)
        print(f"plot written to {args.plot}", file=sys.stderr)
    return EXIT_OK if len(branch.points) > 1 else EXIT_STOPPED


def _csv(result, outputs, fh) -> None:
    import csv

    w = csv.writer(fh)
    head = ["branch", result.parameter, "periods", "stable", "transitions_per_period"]
    for o in outputs:
        head += [f"{o}_max", f"{o}_min", f"{o}_mean", f"{o}_rms"]
    w.writerow(head)
    for b in result.branches:
        for p in b.points:
            row = [b.id, repr(p.value), p.periods, p.stable, p.transitions_per_period]
            for o in outputs:
                s = p.outputs.get(o, {})
                row += [repr(s.get(k, float("nan"))) for k in ("max", "min", "mean", "rms")]
            w.writerow(row)
