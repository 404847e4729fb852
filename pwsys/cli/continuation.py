"""``pwsys continue``: pseudo-arclength continuation of periodic orbits, with bifurcations."""

from __future__ import annotations

import argparse
import sys

from ..analysis.continuation import MAX_STEP, SPECIAL_TYPES, STEP, continuation
from ..analysis.tracking import track
from ..core.options import MAX_EVENTS, N_MAX, TOL
from ..errors import ParameterError
from ..outputs.export import with_unit, write_json
from ..outputs.progress import CountBar
from ..spec import load
from .common import (
    EXIT_OK,
    EXIT_STOPPED,
    add_rerun,
    fail,
    human,
    model_command,
    open_output,
    output_problem,
    plot_problem,
    positive,
    stat_cells,
    stat_header,
    unknown_parameter,
)
from .sweep import _default_output


def add(sub: argparse._SubParsersAction) -> None:
    c = model_command(sub, "continue", "continuation of periodic orbits through folds, with "
                      "bifurcations (fold, period doubling, torus, grazing, vanishing "
                      "segment)", scan="parameter to continue in, e.g. f")
    c.add_argument("--start", metavar="VALUE|FILE.json",
                   help="where to start (default: A): a parameter value (the attracting "
                        "steady state there starts the branch, followed both ways if "
                        "inside), or the JSON of `pwsys steady` (its orbit starts it)")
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
                        "dashed, special points marked); with --track, the curves in the "
                        "two parameters")
    add_rerun(c)
    c.add_argument("--track", choices=SPECIAL_TYPES, metavar="KIND",
                   help="follow the special points of this kind (grazing, fold, "
                        "period_doubling, torus, vanishing_segment) in two parameters")
    c.add_argument("--param2", metavar="NAME", help="the second parameter of --track")
    c.add_argument("--range2", nargs=2, type=float, metavar=("C", "D"),
                   help="its range (from C to D)")
    c.add_argument("--num2", type=int, default=21, metavar="N",
                   help="values of the second parameter (default 21)")


def run(args: argparse.Namespace) -> int:
    problem = output_problem(args.json, args.csv, args.plot, args.rerun, inputs=(args.model,))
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
    if args.track or args.param2 or args.range2:
        if not (args.track and args.param2 and args.range2) or args.num2 < 2:
            return fail("pwsys: --track needs --param2 NAME and --range2 C D (and --num2 of "
                        "at least 2)")
        return _track(args, model, lo, hi, fixed)
    start = _start(args, model, fixed)
    bar = CountBar(1000, "continuation")
    result = continuation(model, args.param, lo, hi, params=fixed, start=start,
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
    if args.rerun or args.spawn:
        from ..analysis.sweep import SweepResult
        from ..outputs.rerun_sink import record_sweep

        # Each branch as a curve (labelled branch=<id>), each orbit simulated again from
        # its stored start, one period (no steady state searched again).
        curves = [SweepResult(result.model, result.parameter,
                              {**fixed, **({"branch": b.id} if len(result.branches) > 1
                                           else {})}, b.points, units=result.units)
                  for b in result.branches]
        record_sweep(curves, model, args.rerun, outputs=outputs, spawn=args.spawn,
                     recording_name=model.name)
        if args.rerun:
            print(f"recording written to {args.rerun}", file=sys.stderr)
    return EXIT_OK if len(branch.points) > 1 else EXIT_STOPPED


def _csv(result, outputs, fh) -> None:
    import csv

    w = csv.writer(fh)
    head = ["branch", with_unit(result.parameter, result.units), "periods", "stable",
            "transitions_per_period"]
    w.writerow(head + stat_header(outputs, result.units))
    for b in result.branches:
        for p in b.points:
            row = [b.id, repr(p.value), p.periods, p.stable, p.transitions_per_period]
            w.writerow(row + stat_cells(p, outputs))


def _track(args: argparse.Namespace, model, lo: float, hi: float, fixed: dict) -> int:
    import numpy as np

    unknown_parameter(model, args.param2)
    values2 = np.linspace(args.range2[0], args.range2[1], args.num2)
    bar = CountBar(len(values2), "tracking")
    try:
        start = None if args.start is None else float(args.start)
    except ValueError:
        raise ParameterError("--start with --track is a value of the first parameter"
                             ) from None
    result = track(model, args.track, args.param, lo, hi, args.param2, values2,
                   params=fixed, n_max=args.n_max, tol=args.tol, start=start,
                   progress=lambda d, t: bar.update(d, t))
    out = human(args)
    print(f"{model.name}: {len(result.curves)} {args.track} curve(s) in ({args.param}, "
          f"{args.param2})", file=out)
    for c in result.curves:
        what = f" ({c.detail})" if c.detail else ""
        print(f"  {args.track}{what}: {len(c.points)} points; {c.message}", file=out)
        for sp, q in zip(c.points, c.q, strict=True):
            print(f"    {args.param} = {sp.value:.12g}  {args.param2} = {q:.12g}", file=out)
    if args.json:
        with open_output(args.json) as fh:
            write_json(result.as_dict(), fh)
    if args.csv:
        import csv

        with open_output(args.csv) as fh:
            w = csv.writer(fh)
            w.writerow(["curve", "type", "detail", args.param, args.param2])
            for k, c in enumerate(result.curves):
                for sp, q in zip(c.points, c.q, strict=True):
                    w.writerow([k, c.type, c.detail, repr(sp.value), repr(q)])
    if args.plot:
        from ..outputs.plots import plot_curves

        plot_curves(result, args.plot)
        print(f"plot written to {args.plot}", file=sys.stderr)
    return EXIT_OK if result.curves else EXIT_STOPPED


def _start(args: argparse.Namespace, model, fixed: dict):
    """``--start``: a number, or a steady state's JSON (its orbit, found again by Newton
    from its stored start at its parameter values)."""
    if args.start is None:
        return None
    try:
        return float(args.start)
    except ValueError:
        pass
    import json

    import numpy as np

    from ..analysis.orbit import OrbitGuess
    from ..analysis.steady import steady_state

    try:
        with open(args.start, encoding="utf-8") as fh:
            doc = json.load(fh)
        x0 = np.array([float(doc["x0"][name]) for name in model.state_names])
        value = float(doc["parameters"][args.param])
        guess = OrbitGuess(x0=x0, mode0=str(doc["mode0"]), periods=int(doc["periods"]))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ParameterError(f"--start {args.start}: not a number nor the JSON of `pwsys "
                             f"steady` with x0, mode0, periods and {args.param} ({exc})"
                             ) from None
    return steady_state(model, params={**fixed, args.param: value}, guess=guess,
                        n_max=args.n_max, tol=args.tol)
