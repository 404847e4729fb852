"""``pwsys steady``: the periodic steady state by shooting."""

from __future__ import annotations

import argparse
import sys

from ..analysis.steady import steady_state
from ..core.options import MAX_EVENTS, N_MAX, STEADY_MAX_WALL, TOL, SimOptions
from ..outputs.export import write_json
from ..spec import load
from .common import (
    EXIT_OK,
    EXIT_STOPPED,
    add_method,
    add_rerun,
    add_starts,
    fail,
    human,
    model_command,
    open_output,
    output_problem,
    positive,
)


def add(sub: argparse._SubParsersAction) -> None:
    st = model_command(sub, "steady", "periodic steady state by shooting")
    st.add_argument("--n-max", type=int, default=N_MAX,
                    help=f"largest period-n searched (default {N_MAX})")
    st.add_argument("--tol", type=positive, default=TOL,
                    help=f"periodicity tolerance (default {TOL:g})")
    st.add_argument("--max-wall", type=positive, default=STEADY_MAX_WALL, metavar="SECONDS",
                    help=f"wall-clock bound of the search (default {STEADY_MAX_WALL:g} s)")
    st.add_argument("--max-events", type=int, default=MAX_EVENTS, metavar="N",
                    help=f"transitions allowed per period (default {MAX_EVENTS:,})")
    add_starts(st)
    st.add_argument("--json", metavar="FILE", help="write the orbit as JSON ('-' for stdout)")
    add_method(st)
    add_rerun(st)


def run(args: argparse.Namespace) -> int:
    problem = output_problem(args.json, args.rerun, inputs=(args.model,))
    if problem:
        return fail(problem)
    if args.n_max < 1 or args.max_events < 1:
        return fail("pwsys: --n-max and --max-events must be at least 1")
    model = load(args.model)
    overrides = dict(args.param_values)
    orbit = steady_state(model, params=overrides, n_max=args.n_max, tol=args.tol,
                         method=args.method, max_wall=args.max_wall, starts=args.starts,
                         options=SimOptions(max_events=args.max_events))
    if args.rerun or args.spawn:
        from ..outputs.rerun_sink import record_orbit

        record_orbit(orbit, model.numeric(overrides), args.rerun, spawn=args.spawn,
                     recording_name=model.name, parameters=overrides)
        if args.rerun:
            print(f"recording written to {args.rerun}", file=sys.stderr)
    out = human(args)
    if orbit.converged:
        mult = max((abs(m) for m in orbit.floquet_multipliers), default=0.0)
        print(f"{model.name}: period-{orbit.periods} orbit ({orbit.method}, residual "
              f"{orbit.residual:.1e}), {'stable' if orbit.stable else 'UNSTABLE'} "
              f"(max |Floquet multiplier| {mult:.4g}), {orbit.transitions_per_period:g} "
              "transitions per period", file=out)
        if orbit.other_start:
            print(f"  {orbit.message}", file=out)
        fr = ", ".join(f"{k} {v:.1%}" for k, v in orbit.mode_fraction.items())
        print(f"  time in modes: {fr}", file=out)
        for name, s in orbit.outputs.items():
            print(f"  {name:>12}: max {s.max: .6g}  min {s.min: .6g}  mean {s.mean: .6g}  "
                  f"rms {s.rms: .6g}", file=out)
    else:
        print(f"{model.name}: not periodic: {orbit.message}", file=out)
    if args.json:
        with open_output(args.json) as fh:
            write_json(orbit.as_dict(), fh)
    return EXIT_OK if orbit.converged else EXIT_STOPPED
