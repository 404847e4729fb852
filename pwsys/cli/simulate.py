"""``pwsys simulate``: one run with exact transitions, to JSON/CSV/rerun."""

from __future__ import annotations

import argparse
import contextlib
import sys

from ..core import ObserverGroup, SimOptions, simulate
from ..outputs.export import trajectory_dict, write_csv, write_json
from ..outputs.progress import ProgressBar
from ..spec import load
from .common import (
    EXIT_OK,
    EXIT_STOPPED,
    add_method,
    add_rerun,
    fail,
    model_command,
    open_output,
    output_problem,
    positive,
)

MAX_SAMPLES = 5e7


def add(sub: argparse._SubParsersAction) -> None:
    s = model_command(sub, "simulate", "simulate a model with exact transitions")
    s.add_argument("--t-end", type=positive, required=True, help="end time (s)")
    s.add_argument("--dt-out", type=positive, default=None,
                   help="output sample step (s); default t_end/1000")
    s.add_argument("--max-events", type=int, default=SimOptions.max_events,
                   help="stop after this many transitions")
    s.add_argument("--max-wall", type=positive, default=SimOptions.max_wall,
                   help="stop after this many seconds of wall time (default 3600)")
    add_method(s)
    add_rerun(s)
    s.add_argument("--event-samples", action="store_true",
                   help="also sample both sides of every transition (left and right limits "
                        "at its time), so plots show corners and jumps")
    s.add_argument("--json", metavar="FILE", help="write the run as JSON ('-' for stdout)")
    s.add_argument("--csv", metavar="FILE", help="write the samples as CSV ('-' for stdout)")


def run(args: argparse.Namespace) -> int:
    if args.max_events < 1:
        return fail("pwsys: --max-events must be at least 1")
    problem = output_problem(args.json, args.csv, args.rerun, inputs=(args.model,))
    if problem:
        return fail(problem)
    model = load(args.model)
    overrides = dict(args.param_values)
    numeric = model.numeric(overrides)  # the parameters checked, with their lines
    # The loaded model runs (a composed one generates the combinations the run reaches);
    # a solver choice is for smoothed models, whose numbers are fixed here.
    target, params = (numeric.with_solver(method=args.method), None) if (
        args.method and numeric.smooth) else (model, overrides)
    t0 = numeric.structure.t0
    if args.t_end <= t0:
        return fail(f"{args.model}: --t-end {args.t_end:g} must be later than the model's "
                    f"initial time {t0:g}")
    dt = args.dt_out if args.dt_out is not None else (args.t_end - t0) / 1000
    count = (args.t_end - t0) / dt
    if count > MAX_SAMPLES:
        return fail(f"pwsys: --dt-out {dt:g} over {args.t_end - t0:g} s gives {count:.3g} "
                    f"samples (limit {MAX_SAMPLES:g}); use a larger --dt-out")
    options = SimOptions(max_events=args.max_events, max_wall=args.max_wall)
    recorder = None
    if args.rerun or args.spawn:
        from ..outputs.rerun_sink import RerunRecorder

        recorder = RerunRecorder(args.rerun, spawn=args.spawn, recording_name=model.name,
                                 parameters=overrides)
    with recorder if recorder is not None else contextlib.nullcontext():
        traj = simulate(target, args.t_end, params=params, dt_out=args.dt_out, options=options,
                        event_samples=args.event_samples,
                        observer=ObserverGroup(ProgressBar(), recorder))
    if args.rerun:
        print(f"recording written to {args.rerun}", file=sys.stderr)
    try:
        if args.json:
            with open_output(args.json) as fh:
                write_json(trajectory_dict(traj, model.name), fh)
        if args.csv:
            with open_output(args.csv) as fh:
                write_csv(traj, fh)
    except OSError as exc:
        return fail(f"pwsys: cannot write results: {exc}")
    counts: dict[str, int] = {}
    for tr in traj.transitions:
        key = f"{tr.source}->{tr.target}"
        counts[key] = counts.get(key, 0) + 1
    summary = ", ".join(f"{k} x{v}" for k, v in counts.items()) or "none"
    print(f"{model.name}: t = {t0:g} .. {traj.final_time:.6g} s, {len(traj.t)} samples, "
          f"{len(traj.transitions)} transitions ({summary})", file=sys.stderr)
    for tr in [tr for tr in traj.transitions if tr.alternatives][:5]:
        print(f"{args.model}: at t={tr.t:.12g} '{tr.name}' was taken, but "
              f"{'; '.join(tr.alternatives)} was consistent too and equally preferred "
              "(the motion is not unique there)", file=sys.stderr)
    if not traj.completed:
        print(f"{args.model}: stopped early: {traj.message}", file=sys.stderr)
        return EXIT_STOPPED
    return EXIT_OK
