"""The ``pwsys`` command: argument parsing and printing only.

Exit codes: 0 success, 2 a bad model file or bad arguments (one
``FILE:LINE: message`` line per problem, no traceback), 3 a run that stopped
early (event loop, Zeno behaviour, ``max_events``; the results up to that
point are still written).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Sequence
from typing import IO

from . import __version__
from .core.engine import ObserverGroup, SimOptions, simulate
from .errors import ModelError, ParameterError, PwsysError, SimulationError
from .outputs.export import atomic_open, trajectory_dict, write_csv, write_json
from .outputs.progress import ProgressBar
from .spec import load

EXIT_OK, EXIT_BAD_INPUT, EXIT_STOPPED = 0, 2, 3
MAX_SAMPLES = 5e7
SOLVERS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")
ENGINES = ("auto", "compiled", "numpy")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse exits 2 as well; keep it one line
        self.print_usage(sys.stderr)
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def _param(text: str) -> tuple[str, str]:
    name, sep, value = text.partition("=")
    if not sep or not name.strip() or not value.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got '{text}'")
    return name.strip(), value.strip()


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not v > 0 or v != v or v == float("inf"):
        raise argparse.ArgumentTypeError(f"'{text}' must be a positive number")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="pwsys", description="Piecewise-linear hybrid systems: exact "
                                          "transitions from YAML models.")
    p.add_argument("--version", action="version", version=f"pwsys {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    c = sub.add_parser("check", help="validate a model file and summarise it")
    c.add_argument("model", help="model YAML file")

    s = sub.add_parser("simulate", help="simulate a model with exact transitions")
    s.add_argument("model", help="model YAML file")
    _common_params(s)
    s.add_argument("--t-end", type=_positive, required=True, help="end time (s)")
    s.add_argument("--dt-out", type=_positive, default=None,
                   help="output sample step (s); default t_end/1000")
    s.add_argument("--max-events", type=int, default=SimOptions.max_events,
                   help="stop after this many transitions")
    s.add_argument("--max-wall", type=_positive, default=SimOptions.max_wall,
                   help="stop after this many seconds of wall time (default 3600)")
    s.add_argument("--method", choices=SOLVERS,
                   help="solve_ivp method for non-linear (smoothed) modes (default: the "
                        "model's solver, else RK45)")
    _rerun_flags(s)
    s.add_argument("--json", metavar="FILE", help="write the run as JSON ('-' for stdout)")
    s.add_argument("--csv", metavar="FILE", help="write the samples as CSV ('-' for stdout)")
    st = sub.add_parser("steady", help="periodic steady state by shooting")
    st.add_argument("model", help="model YAML file")
    _common_params(st)
    st.add_argument("--n-max", type=int, default=8, help="largest period-n searched (default 8)")
    st.add_argument("--tol", type=_positive, default=1e-10, help="periodicity tolerance")
    st.add_argument("--json", metavar="FILE", help="write the orbit as JSON ('-' for stdout)")
    st.add_argument("--method", choices=SOLVERS,
                    help="solve_ivp method for non-linear (smoothed) modes")
    _engine_flag(st)
    _rerun_flags(st)

    sw = sub.add_parser("sweep", help="steady-state frequency-response sweep")
    sw.add_argument("model", help="model YAML file")
    sw.add_argument("--param", required=True, help="parameter to sweep, e.g. f")
    sw.add_argument("--range", nargs=2, type=float, required=True, metavar=("A", "B"))
    sw.add_argument("--num", type=int, default=50, help="number of values (default 50)")
    _common_params(sw)
    sw.add_argument("--vary", type=_vary, metavar="NAME=V1,V2,...",
                    help="a family of sweeps, one per value of a second parameter")
    sw.add_argument("--outputs", nargs="+", metavar="NAME", help="outputs to plot/tabulate")
    sw.add_argument("--mode", help="locked mode for the shaded linear-theory regime "
                                   "(default: the initial mode)")
    sw.add_argument("--method", choices=SOLVERS,
                    help="solve_ivp method for non-linear (smoothed) modes")
    sw.add_argument("--n-max", type=int, default=8)
    sw.add_argument("--tol", type=_positive, default=1e-10)
    sw.add_argument("--workers", type=int, default=1, help="local processes (default 1)")
    _engine_flag(sw)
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
    _rerun_flags(sw)

    b = sub.add_parser("boundaries", help="stick-slip boundaries by linear theory")
    b.add_argument("model", help="model YAML file")
    b.add_argument("--param", required=True)
    b.add_argument("--range", nargs=2, type=float, required=True, metavar=("A", "B"))
    b.add_argument("--mode", help="locked mode (default: the initial mode)")
    b.add_argument("--num", type=int, default=400, help="scan points before refinement")
    _common_params(b)
    b.add_argument("--vary", type=_vary, metavar="NAME=V1,V2,...")
    b.add_argument("--json", metavar="FILE", help="intervals as JSON ('-' for stdout)")
    b.add_argument("--plot", metavar="FILE.png", help="regime plot (Fig 5 style)")
    r = sub.add_parser("replay", help="open a .rrd recording in the rerun viewer")
    r.add_argument("file", help="a recording written with --rerun")

    v = sub.add_parser("validate", help="run the validation suite (from a source checkout)")
    v.add_argument("--out", default="validation-report", metavar="DIR",
                   help="where report.md and the figures go (default validation-report/)")
    v.add_argument("--case", action="append", dest="cases", metavar="NAME",
                   help="run only this case (repeatable)")
    v.add_argument("--suite", default=".", metavar="DIR",
                   help="the repository root holding validation/ (default: current directory)")
    wu = sub.add_parser("warmup", help="compile the numba kernel for this machine now "
                                       "(it is kept on disk; otherwise the first run does it)")
    wu.add_argument("--part", choices=("all", "steady", "sweep"), default="all",
                    help="which entry points (default all)")
    bn = sub.add_parser("bench", help="run the benchmark suite (from a source checkout)")
    bn.add_argument("--quick", action="store_true", help="a smoke run in well under a minute")
    bn.add_argument("--json", metavar="PATH",
                    help="results as JSON (default validation-report/bench.json; '-' for "
                         "stdout)")
    bn.add_argument("--suite", metavar="DIR",
                    help="the repository root holding validation/ (default: the current "
                         "directory, else the checkout this pwsys was imported from)")
    return p


def _engine_flag(p: argparse.ArgumentParser) -> None:
    # Checked in the command, not by argparse choices: a bad name is one line, exit 2.
    p.add_argument("--engine", default="auto", metavar="{auto,compiled,numpy}",
                   help="steady-state engine: the numba kernel, the numpy reference, or "
                        "auto (the kernel where it applies; default)")


def _compile_notice(engine: str) -> None:
    """Say so before the first compiled run on this machine makes the user wait."""
    if engine == "numpy":
        return
    from .core.compiled import cache_is_warm

    if not cache_is_warm():
        print("pwsys: compiling the numba kernel for this machine (first run only, one to two "
              "minutes; --engine numpy skips it, `pwsys warmup` does it ahead)",
              file=sys.stderr, flush=True)


def _bad_engine(args: argparse.Namespace) -> bool:
    if args.engine in ENGINES:
        return False
    print(f"pwsys: --engine must be one of {', '.join(ENGINES)}, not '{args.engine}'",
          file=sys.stderr)
    return True


def _rerun_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rerun", metavar="FILE.rrd",
                   help="record every transition, state and output for the rerun viewer")
    p.add_argument("--spawn", action="store_true",
                   help="open the rerun viewer and stream to it (needs a display)")


def _common_params(p: argparse.ArgumentParser) -> None:
    p.add_argument("-p", "--param-value", dest="param_values", action="append", type=_param,
                   default=[], metavar="NAME=VALUE", help="override a parameter (repeatable)")


def _vary(text: str) -> tuple[str, list[str]]:
    name, sep, rest = text.partition("=")
    values = [v.strip() for v in rest.split(",") if v.strip()]
    if not sep or not name.strip() or not values:
        raise argparse.ArgumentTypeError(f"expected NAME=V1,V2,..., got '{text}'")
    return name.strip(), values


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pwsys`` command; returns the exit code."""
    args = build_parser().parse_args(argv)
    commands = {"check": _check, "simulate": _simulate, "steady": _steady, "sweep": _sweep,
                "boundaries": _boundaries, "validate": _validate, "replay": _replay,
                "bench": _bench, "warmup": _warmup}
    try:
        return commands[args.command](args)
    except ModelError as exc:
        for d in exc.diagnostics:
            print(d, file=sys.stderr)
        return EXIT_BAD_INPUT
    except ParameterError as exc:
        name = getattr(args, "model", "pwsys")
        where = f"{name}:{exc.line}" if exc.line else name
        print(f"{where}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SimulationError as exc:
        print(f"{getattr(args, 'model', 'pwsys')}: simulation failed: {exc}", file=sys.stderr)
        return EXIT_STOPPED
    except PwsysError as exc:  # pragma: no cover - every subclass is handled above
        print(f"pwsys: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("pwsys: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `pwsys simulate ... --json - | head`
        sys.stderr.close()
        return EXIT_OK


def _replay(args: argparse.Namespace) -> int:
    from .outputs.rerun_sink import replay

    return int(replay(args.file))


def _check(args: argparse.Namespace) -> int:
    model = load(args.model)
    print(model.summary())
    print("OK")
    return EXIT_OK


def _unwritable(path: str | None) -> str:
    """Why ``path`` cannot be written ('' if it can), checked before a long run."""
    if path is None or path == "-":
        return ""
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        return f"directory '{parent}' does not exist"
    if os.path.isdir(path):
        return "it is a directory"
    if not os.access(parent, os.W_OK):
        return f"directory '{parent}' is not writable"
    return ""


def _open(path: str) -> contextlib.AbstractContextManager[IO[str]]:
    if path == "-":
        return contextlib.nullcontext(sys.stdout)
    return atomic_open(path)


def _simulate(args: argparse.Namespace) -> int:
    if args.max_events < 1:
        print("pwsys: --max-events must be at least 1", file=sys.stderr)
        return EXIT_BAD_INPUT
    problem = _check_outputs(args.json, args.csv, args.rerun)
    if problem:
        print(problem, file=sys.stderr)
        return EXIT_BAD_INPUT
    model = load(args.model)
    hybrid = model.instantiate(dict(args.param_values))
    if args.method:
        hybrid.solver["method"] = args.method
    if args.t_end <= hybrid.t0:
        print(f"{args.model}: --t-end {args.t_end:g} must be later than the model's initial "
              f"time {hybrid.t0:g}", file=sys.stderr)
        return EXIT_BAD_INPUT
    dt = args.dt_out if args.dt_out is not None else (args.t_end - hybrid.t0) / 1000
    count = (args.t_end - hybrid.t0) / dt
    if count > MAX_SAMPLES:
        print(f"pwsys: --dt-out {dt:g} over {args.t_end - hybrid.t0:g} s gives {count:.3g} "
              f"samples (limit {MAX_SAMPLES:g}); use a larger --dt-out", file=sys.stderr)
        return EXIT_BAD_INPUT
    options = SimOptions(max_events=args.max_events, max_wall=args.max_wall)
    recorder = _recorder(args, model.name)
    with recorder if recorder is not None else contextlib.nullcontext():
        traj = simulate(hybrid, args.t_end, dt_out=args.dt_out, options=options,
                        observer=ObserverGroup(ProgressBar(), recorder))
    if args.rerun:
        print(f"recording written to {args.rerun}", file=sys.stderr)
    try:
        if args.json:
            with _open(args.json) as fh:
                write_json(trajectory_dict(traj, model.name), fh)
        if args.csv:
            with _open(args.csv) as fh:
                write_csv(traj, fh)
    except OSError as exc:
        print(f"pwsys: cannot write results: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    counts: dict[str, int] = {}
    for tr in traj.transitions:
        key = f"{tr.source}->{tr.target}"
        counts[key] = counts.get(key, 0) + 1
    summary = ", ".join(f"{k} x{v}" for k, v in counts.items()) or "none"
    print(f"{model.name}: t = {hybrid.t0:g} .. {traj.final_time:.6g} s, {len(traj.t)} samples, "
          f"{len(traj.transitions)} transitions ({summary})", file=sys.stderr)
    if not traj.completed:
        print(f"{args.model}: stopped early: {traj.message}", file=sys.stderr)
        return EXIT_STOPPED
    return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())


def _recorder(args: argparse.Namespace, name: str):
    """A rerun recorder for --rerun/--spawn, or None (rerun is imported only then)."""
    if not (args.rerun or args.spawn):
        return None
    from .outputs.rerun_sink import RerunRecorder

    return RerunRecorder(args.rerun, spawn=args.spawn, recording_name=name,
                         parameters=dict(args.param_values))


def _say(args: argparse.Namespace) -> IO[str]:
    """Where human-readable results go: stdout, unless stdout carries the JSON."""
    return sys.stderr if "-" in (getattr(args, "json", None), getattr(args, "csv", None)) \
        else sys.stdout


def _check_outputs(*paths: str | None) -> str:
    for path in paths:
        problem = _unwritable(path)
        if problem:
            return f"pwsys: cannot write '{path}': {problem}"
    dashes = sum(p == "-" for p in paths)
    if dashes > 1:
        return "pwsys: only one of --json/--csv may use standard output ('-')"
    return ""


def _steady(args: argparse.Namespace) -> int:
    from .analysis.periodic import steady_state
    from .outputs.export import write_json as _write

    problem = _check_outputs(args.json, args.rerun)
    if problem:
        print(problem, file=sys.stderr)
        return EXIT_BAD_INPUT
    if _bad_engine(args):
        return EXIT_BAD_INPUT
    model = load(args.model)
    hybrid = model.instantiate(dict(args.param_values))
    if args.method:
        hybrid.solver["method"] = args.method
    if not hybrid.smooth:
        _compile_notice(args.engine)
    orbit = steady_state(hybrid, n_max=args.n_max, tol=args.tol, engine=args.engine)
    if args.rerun or args.spawn:
        from .outputs.rerun_sink import record_orbit

        record_orbit(orbit, hybrid, args.rerun, spawn=args.spawn, recording_name=model.name,
                     parameters=dict(args.param_values))
        if args.rerun:
            print(f"recording written to {args.rerun}", file=sys.stderr)
    out = _say(args)
    if orbit.converged:
        mult = max((abs(m) for m in orbit.floquet_multipliers), default=0.0)
        print(f"{model.name}: period-{orbit.periods} orbit ({orbit.method}, residual "
              f"{orbit.residual:.1e}), {'stable' if orbit.stable else 'UNSTABLE'} "
              f"(max |Floquet multiplier| {mult:.4g}), {orbit.transitions_per_period:g} "
              "transitions per period", file=out)
        fr = ", ".join(f"{k} {v:.1%}" for k, v in orbit.mode_fraction.items())
        print(f"  time in modes: {fr}", file=out)
        for name, st in orbit.outputs.items():
            print(f"  {name:>12}: max {st.max: .6g}  min {st.min: .6g}  mean {st.mean: .6g}  "
                  f"rms {st.rms: .6g}", file=out)
    else:
        print(f"{model.name}: not periodic: {orbit.message}", file=out)
    print(f"  engine: {orbit.engine}", file=out)
    if args.json:
        with _open(args.json) as fh:
            _write(orbit.as_dict(), fh)
    return EXIT_OK if orbit.converged else EXIT_STOPPED


def _family(args: argparse.Namespace) -> list[dict[str, str]]:
    base = dict(args.param_values)
    if not args.vary:
        return [base]
    name, values = args.vary
    if name in base:
        raise ParameterError(f"'{name}' is both varied and fixed with -p")
    return [{**base, name: v} for v in values]


def _sweep(args: argparse.Namespace) -> int:
    import numpy as np

    from .analysis.boundaries import boundaries
    from .analysis.checkpoint import Checkpoint, sweep_header
    from .analysis.sweep import CHUNK, sweep
    from .outputs.export import write_json as _write
    from .outputs.progress import CountBar

    problem = _check_outputs(args.json, args.csv, args.plot, args.checkpoint, args.rerun)
    if problem:
        print(problem, file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.num < 1 or args.workers < 1:
        print("pwsys: --num and --workers must be at least 1", file=sys.stderr)
        return EXIT_BAD_INPUT
    if _bad_engine(args):
        return EXIT_BAD_INPUT
    model = load(args.model)
    text = open(args.model, encoding="utf-8").read()
    if args.param not in model.parameter_names:
        raise ParameterError(f"unknown parameter '{args.param}' (parameters: "
                             f"{', '.join(model.parameter_names)})")
    outputs = args.outputs or [_default_output(model)]
    for o in outputs:
        if o not in model.state_names + model.output_names:
            raise ParameterError(f"unknown output '{o}' (have: "
                                 f"{', '.join(model.state_names + model.output_names)})")
    family = _family(args)
    for fixed in family:
        model.parameters({**fixed, args.param: args.range[0]})
    values = np.linspace(args.range[0], args.range[1], args.num)
    executor, client = None, None
    if args.scheduler:
        try:
            from distributed import Client
        except ImportError:
            print("pwsys: --scheduler needs dask.distributed (pip install 'pwsys[dask]')",
                  file=sys.stderr)
            return EXIT_BAD_INPUT
        try:
            client = Client(args.scheduler, timeout="5s")
        except OSError as exc:
            print(f"pwsys: cannot reach the Dask scheduler at {args.scheduler}: {exc}",
                  file=sys.stderr)
            return EXIT_BAD_INPUT
        executor = client.get_executor()
    ckpt_path = args.checkpoint or (next((p for p in (args.json, args.csv, args.plot)
                                          if p and p != "-"), "pwsys-sweep") + ".partial.jsonl")
    header = sweep_header(text, args.param, values.tolist(), family, args.n_max, args.tol,
                          CHUNK, args.method)
    ckpt = Checkpoint(ckpt_path, header, resume=args.resume)
    if not args.method and not model.smooth:
        _compile_notice(args.engine)
    bar = CountBar(len(values) * len(family), "sweep")
    results = []
    try:
        for k, fixed in enumerate(family):
            offset = k * len(values)
            results.append(sweep(text, args.model, args.param, values, fixed=fixed,
                                 workers=args.workers, executor=executor, n_max=args.n_max,
                                 tol=args.tol, checkpoint=ckpt, curve=k, method=args.method,
                                 engine=args.engine,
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
    for fixed in family:
        try:
            regimes.append(boundaries(model.instantiate, args.param, *args.range,
                                      mode=args.mode, fixed=fixed, model_name=model.name))
        except (SimulationError, KeyError) as exc:
            print(f"pwsys: no linear-theory regime shading: {exc}", file=sys.stderr)
            regimes = []
            break
    out = _say(args)
    failed = sum(not p.converged for r in results for p in r.points)
    print(f"{model.name}: {len(values) * len(family)} steady states of {args.param} in "
          f"[{args.range[0]:g}, {args.range[1]:g}], {failed} not periodic", file=out)
    print(f"  engine: {_engines_used(results)}", file=out)
    if args.json:
        doc = {"model": model.name, "parameter": args.param,
               "vary": args.vary[0] if args.vary else None,
               "curves": [r.as_dict() for r in results],
               "boundaries": [r.as_dict() for r in regimes]}
        with _open(args.json) as fh:
            _write(doc, fh)
    if args.csv:
        with _open(args.csv) as fh:
            _sweep_csv(results, outputs, args.vary[0] if args.vary else None, fh)
    if args.plot:
        from .outputs.plots import plot_sweep

        plot_sweep(results, outputs, args.plot, vary=args.vary[0] if args.vary else None,
                   regimes=regimes)
        print(f"plot written to {args.plot}", file=sys.stderr)
    if args.rerun or args.spawn:
        from .outputs.rerun_sink import record_sweep

        record_sweep(results, model.instantiate, args.rerun, outputs=outputs, n_max=args.n_max,
                     tol=args.tol, spawn=args.spawn, recording_name=model.name)
        if args.rerun:
            print(f"recording written to {args.rerun}", file=sys.stderr)
    ckpt.close(remove=True)
    errors = [p for r in results for p in r.points if p.method == "error"]
    for p in errors[:5]:
        print(f"pwsys: {args.param}={p.value:g} failed: {p.message}", file=sys.stderr)
    return EXIT_OK


def _engines_used(results) -> str:
    """The engines the points ran on: 'numpy', or 'compiled (190), numpy (10)'."""
    counts: dict[str, int] = {}
    for r in results:
        for p in r.points:
            key = p.engine or "none (failed)"
            counts[key] = counts.get(key, 0) + 1
    if len(counts) == 1:
        return next(iter(counts))
    return ", ".join(f"{k} ({v})" for k, v in sorted(counts.items()))


def _default_output(model) -> str:
    names = [n for n, c in zip(model.state_names, model.cyclic, strict=True) if not c]
    return "delta2" if "delta2" in names else names[0]


def _sweep_csv(results, outputs, vary, fh) -> None:
    import csv

    w = csv.writer(fh)
    head = ([vary] if vary else []) + [results[0].parameter, "converged", "periods",
                                       "transitions_per_period"]
    for o in outputs:
        head += [f"{o}_max", f"{o}_min", f"{o}_mean", f"{o}_rms"]
    w.writerow(head)
    for r in results:
        for p in r.points:
            row = ([r.fixed.get(vary)] if vary else []) + [
                repr(p.value), p.converged, p.periods, p.transitions_per_period]
            for o in outputs:
                st = p.outputs.get(o, {})
                row += [repr(st.get(k, float("nan"))) for k in ("max", "min", "mean", "rms")]
            w.writerow(row)


def _boundaries(args: argparse.Namespace) -> int:
    from .analysis.boundaries import boundaries
    from .outputs.export import write_json as _write

    problem = _check_outputs(args.json, args.plot)
    if problem:
        print(problem, file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.num < 2:
        print("pwsys: --num must be at least 2", file=sys.stderr)
        return EXIT_BAD_INPUT
    model = load(args.model)
    if args.param not in model.parameter_names:
        raise ParameterError(f"unknown parameter '{args.param}'")
    if args.mode is not None and args.mode not in model.mode_names:
        raise ParameterError(f"unknown mode '{args.mode}' (modes: "
                             f"{', '.join(model.mode_names)})")
    lo, hi = args.range
    if not lo < hi:
        print("pwsys: --range A B needs A < B", file=sys.stderr)
        return EXIT_BAD_INPUT
    results = [boundaries(model.instantiate, args.param, lo, hi, mode=args.mode, fixed=fixed,
                          num=args.num, model_name=model.name) for fixed in _family(args)]
    out = _say(args)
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
        with _open(args.json) as fh:
            _write(doc, fh)
    if args.plot:
        from .outputs.plots import plot_boundaries

        plot_boundaries(results, args.plot, vary=args.vary[0] if args.vary else None)
        print(f"plot written to {args.plot}", file=sys.stderr)
    return EXIT_OK


# A tiny forced stick-slip model: the kernel's machine code does not depend on the model
# (all models are the same array types), so compiling it once here serves every model.
_WARMUP_MODEL = """
model: warmup
parameters: {k: 1.0, F: 0.5, P: 1.0, w: 1.0}
states: {x: , v: }
inputs: {u: P*sin(w*t)}
modes:
  stick:
    flow: {x: 0, v: 0}
    transitions:
      - {to: slip, guard: u - F, direction: rising}
  slip:
    flow: {x: v, v: u - F - k*x}
    outputs: {e: v**2/2}
    transitions:
      - {to: stick, guard: v, direction: falling, reset: {v: 0}}
outputs: {e: 0*x}
initial: {mode: stick}
"""


def _warmup(args: argparse.Namespace) -> int:
    import time

    from .analysis.periodic import steady_state
    from .analysis.sweep import sweep
    from .spec import loads

    t = time.perf_counter()
    model = loads(_WARMUP_MODEL, "<warmup>")
    if args.part in ("all", "steady"):
        steady_state(model.instantiate(), engine="compiled")
    if args.part in ("all", "sweep"):
        sweep(_WARMUP_MODEL, "<warmup>", "w", [0.9, 1.0], engine="compiled")
    print(f"pwsys: kernel ready ({args.part}) in {time.perf_counter() - t:.1f} s",
          file=sys.stderr)
    return EXIT_OK


def _validate(args: argparse.Namespace) -> int:
    """Run ``validation/suite.py`` of a source checkout; exit 1 if a case fails."""
    import importlib

    root = os.path.abspath(args.suite)
    if not os.path.isfile(os.path.join(root, "validation", "suite.py")):
        print(f"pwsys: no validation suite under '{root}' (run from the repository root, or "
              "give --suite DIR)", file=sys.stderr)
        return EXIT_BAD_INPUT
    problem = _check_outputs(os.path.join(args.out, "report.md")) if os.path.isdir(args.out) \
        else ""
    if problem:
        print(problem, file=sys.stderr)
        return EXIT_BAD_INPUT
    os.makedirs(args.out, exist_ok=True)
    sys.path.insert(0, root)
    try:
        suite = importlib.import_module("validation.suite")
    finally:
        sys.path.pop(0)
    return int(suite.run(args.out, args.cases))


def _bench_root(suite: str | None) -> str | None:
    """The source checkout holding ``validation/benchmarks``: --suite, cwd, or the package's."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    for root in ([suite] if suite else [os.getcwd(), here]):
        if os.path.isfile(os.path.join(root, "validation", "benchmarks", "runner.py")):
            return os.path.abspath(root)
    return None


def _bench(args: argparse.Namespace) -> int:
    """Run ``validation/benchmarks`` of a source checkout; exit 1 if its accuracy check fails."""
    import importlib

    root = _bench_root(args.suite)
    if root is None:
        where = f"under '{os.path.abspath(args.suite)}'" if args.suite else \
            "in the current directory or next to the installed package"
        print(f"pwsys: no benchmark suite (validation/benchmarks) {where}; run from a source "
              "checkout, or give --suite DIR", file=sys.stderr)
        return EXIT_BAD_INPUT
    argv = (["--quick"] if args.quick else []) + (["--json", args.json] if args.json else [])
    sys.path.insert(0, root)
    try:
        runner = importlib.import_module("validation.benchmarks.runner")
    finally:
        sys.path.pop(0)
    return int(runner.main(argv))
