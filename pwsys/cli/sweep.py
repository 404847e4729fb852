"""``pwsys sweep``: steady-state frequency-response sweeps, checkpointed and resumable."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ..analysis.boundaries import boundaries
from ..analysis.checkpoint import Checkpoint, sweep_header
from ..analysis.sweep import NOT_COMPUTED, sweep
from ..core.options import (
    MAX_EVENTS,
    MAX_SWEEP_POINTS,
    N_MAX,
    POINT_MAX_WALL,
    SWEEP_CHUNK,
    TOL,
)
from ..errors import ParameterError, SimulationError
from ..outputs.export import with_unit, write_json
from ..outputs.progress import CountBar
from ..spec import load
from .common import (
    EXIT_OK,
    EXIT_STOPPED,
    add_method,
    add_rerun,
    add_starts,
    fail,
    family,
    human,
    model_command,
    open_output,
    output_problem,
    plot_problem,
    positive,
    stat_cells,
    stat_header,
    unknown_mode,
    unknown_parameter,
    vary,
)


def add(sub: argparse._SubParsersAction) -> None:
    sw = model_command(sub, "sweep", "steady-state frequency-response sweep",
                       scan="parameter to sweep, e.g. f")
    sw.add_argument("--num", type=int, default=50, help="number of values (default 50)")
    sw.add_argument("--vary", type=vary, metavar="NAME=V1,V2,...",
                    help="a family of sweeps, one per value of a second parameter")
    sw.add_argument("--outputs", nargs="+", metavar="NAME", help="outputs to plot/tabulate")
    sw.add_argument("--mode", help="locked mode for the shaded linear-theory regime "
                                   "(default: the initial mode)")
    add_method(sw)
    sw.add_argument("--n-max", type=int, default=N_MAX, metavar="N",
                    help=f"largest period-n orbit searched at each point (default {N_MAX})")
    sw.add_argument("--tol", type=positive, default=TOL,
                    help=f"periodicity tolerance |P(x) - x| / (1 + |x|) (default {TOL:g}, "
                         "at least 1e-14)")
    sw.add_argument("--max-wall", type=positive, default=POINT_MAX_WALL, metavar="SECONDS",
                    help=f"wall-clock bound of each point's search (default "
                         f"{POINT_MAX_WALL:g} s; a point past it fails, the sweep goes on)")
    sw.add_argument("--max-events", type=int, default=MAX_EVENTS, metavar="N",
                    help=f"transitions allowed per period (default {MAX_EVENTS:,})")
    add_starts(sw)
    sw.add_argument("--workers", type=int, default=1, help="local processes (default 1)")
    sw.add_argument("--scheduler", metavar="ADDRESS",
                    help="run on a Dask distributed scheduler (e.g. tcp://host:8786)")
    sw.add_argument("--json", metavar="FILE", help="results as JSON ('-' for stdout)")
    sw.add_argument("--csv", metavar="FILE", help="results table as CSV ('-' for stdout)")
    sw.add_argument("--plot", metavar="FILE.png", help="frequency-response plot (Fig 13 style)")
    sw.add_argument("--checkpoint", metavar="FILE",
                    help="where finished points are saved as they come (default: next to "
                         "the first output, '<output>.partial.jsonl')")
    sw.add_argument("--resume", action="store_true",
                    help="continue an interrupted sweep from its checkpoint")
    add_rerun(sw)


def run(args: argparse.Namespace) -> int:
    ckpt_path = args.checkpoint or (next((p for p in (args.json, args.csv, args.plot)
                                          if p and p != "-"), "pwsys-sweep") + ".partial.jsonl")
    problem = output_problem(args.json, args.csv, args.plot, ckpt_path, args.rerun,
                             inputs=(args.model,))
    problem = problem or plot_problem(args.plot)
    if problem:
        return fail(problem)
    if min(args.num, args.workers, args.n_max, args.max_events) < 1:
        return fail("pwsys: --num, --workers, --n-max and --max-events must be at least 1")
    total = args.num * (len(args.vary[1]) if args.vary else 1)
    if total > MAX_SWEEP_POINTS:
        return fail(f"pwsys: {total:,} steady states asked for (limit {MAX_SWEEP_POINTS:,}); "
                    "split the sweep or use fewer --num")
    model = load(args.model)
    unknown_parameter(model, args.param)
    unknown_mode(model, args.mode)
    outputs = args.outputs or [_default_output(model)]
    signals = model.state_names + model.output_names
    for o in outputs:
        if o not in signals:
            raise ParameterError(f"unknown output '{o}' (have: {', '.join(signals)})")
    curves = family(args)
    for fixed in curves:  # a bad override fails now, not after the first curve
        model.parameters(fixed)
    values = np.linspace(args.range[0], args.range[1], args.num)
    executor, client = None, None
    if args.scheduler:
        try:
            from distributed import Client
        except ImportError:
            return fail("pwsys: --scheduler needs dask.distributed (pip install 'pwsys[dask]')")
        try:
            client = Client(args.scheduler, timeout="2s")
        except OSError as exc:
            return fail(f"pwsys: cannot reach the Dask scheduler at {args.scheduler}: {exc}")
        executor = client.get_executor()
    header = sweep_header(model.fingerprint, args.param, values.tolist(), curves, args.n_max,
                          args.tol, SWEEP_CHUNK, args.method, args.max_wall, args.max_events,
                          args.starts)
    ckpt = Checkpoint(ckpt_path, header, resume=args.resume)
    bar = CountBar(len(values) * len(curves), "sweep")
    results = []
    try:
        for k, fixed in enumerate(curves):
            offset = k * len(values)
            results.append(sweep(model, args.param, values, params=fixed, workers=args.workers,
                                 executor=executor, n_max=args.n_max, tol=args.tol,
                                 checkpoint=ckpt, curve=k, method=args.method,
                                 max_wall=args.max_wall, max_events=args.max_events,
                                 starts=args.starts,
                                 progress=lambda d, t, o=offset: bar.update(o + d)))
    except KeyboardInterrupt:
        ckpt.close()
        saved = sum(len(p) for p in ckpt.chunks.values())
        print(f"\npwsys: interrupted; {saved} finished points are saved in '{ckpt_path}'; "
              "run the same command with --resume to continue", file=sys.stderr)
        return 130
    finally:
        if client is not None:
            client.close()
    regimes = []
    for fixed in curves:
        try:
            regimes.append(boundaries(model, args.param, *sorted(args.range), params=fixed,
                                      mode=args.mode))
        except (SimulationError, ParameterError) as exc:
            print(f"pwsys: no linear-theory regime shading: {exc}", file=sys.stderr)
            regimes = []
            break
    out = human(args)
    every = [p for r in results for p in r.points]
    counts = {"not periodic": sum(p.method == "none" for p in every),
              "UNSTABLE": sum(p.converged and p.stable is False for p in every),
              "found from other starts (the motion continued there does not settle)":
                  sum(p.other_start for p in every),
              "failed": sum(p.method == "error" for p in every),
              "not computed": sum(p.method == NOT_COMPUTED for p in every)}
    extra = "".join(f", {n} {what}" for what, n in counts.items() if n and what !=
                    "not periodic")
    print(f"{model.name}: {len(every)} steady states of {args.param} in "
          f"[{args.range[0]:g}, {args.range[1]:g}], {counts['not periodic']} not periodic"
          f"{extra}", file=out)
    name = args.vary[0] if args.vary else None
    if args.json:
        doc = {"model": model.name, "parameter": args.param, "vary": name,
               "units": results[0].units if results else {},
               "curves": [r.as_dict() for r in results],
               "boundaries": [r.as_dict() for r in regimes]}
        with open_output(args.json) as fh:
            write_json(doc, fh)
    if args.csv:
        with open_output(args.csv) as fh:
            _csv(results, outputs, name, fh)
    if args.plot:
        from ..outputs.plots import plot_sweep

        plot_sweep(results, outputs, args.plot, vary=name, regimes=regimes)
        print(f"plot written to {args.plot}", file=sys.stderr)
    if args.rerun or args.spawn:
        from ..outputs.rerun_sink import record_sweep

        record_sweep(results, model, args.rerun, outputs=outputs, spawn=args.spawn,
                     recording_name=model.name)
        if args.rerun:
            print(f"recording written to {args.rerun}", file=sys.stderr)
    points = [p for r in results for p in r.points]
    missing = sum(p.method == NOT_COMPUTED for p in points)
    errors = [p for p in points if p.method == "error"]
    for p in errors[:5]:
        print(f"pwsys: {args.param}={p.value:g} failed: {p.message}", file=sys.stderr)
    if missing:
        # What was computed stays in the checkpoint; --resume computes the rest.
        ckpt.close()
        print(f"pwsys: {missing} of {len(points)} points not computed (worker processes "
              f"died); the finished ones are kept in '{ckpt_path}': run the same command "
              "with --resume to compute the rest", file=sys.stderr)
        return EXIT_STOPPED
    ckpt.close(remove=True)
    if len(errors) == len(points):
        print(f"pwsys: every point failed ({len(points)})", file=sys.stderr)
        return EXIT_STOPPED
    return EXIT_OK


def _default_output(model) -> str:
    names = [n for n, c in zip(model.state_names, model.cyclic, strict=True) if not c]
    return "delta2" if "delta2" in names else names[0]


def _csv(results, outputs, vary_name, fh) -> None:
    import csv

    w = csv.writer(fh)
    units = results[0].units
    head = ([with_unit(vary_name, units)] if vary_name else []) + [
        with_unit(results[0].parameter, units), "converged", "periods", "stable",
        "transitions_per_period"]
    w.writerow(head + stat_header(outputs, units))
    for r in results:
        for p in r.points:
            row = ([r.fixed.get(vary_name)] if vary_name else []) + [
                repr(p.value), p.converged, p.periods, p.stable, p.transitions_per_period]
            w.writerow(row + stat_cells(p, outputs))
