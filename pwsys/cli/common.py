"""What every command shares: argument types, flags, output checks, exit codes."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
from collections.abc import Mapping
from typing import IO

from ..core.options import OTHER_STARTS
from ..errors import ParameterError
from ..outputs.export import atomic_open, with_unit

EXIT_OK, EXIT_BAD_INPUT, EXIT_STOPPED = 0, 2, 3
SOLVERS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (argparse exits 2 as well)."""

    def error(self, message: str) -> None:
        self.print_usage(sys.stderr)
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def param(text: str) -> tuple[str, float | str]:
    """``NAME=VALUE`` of ``-p``: a number, or an expression of other parameters."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip() or not value.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got '{text}'")
    return name.strip(), _number_or_text(value.strip())


def _number_or_text(value: str) -> float | str:
    """A finite number as a float (so that results record it as a number), anything else
    as written (an expression such as ``0.1*I1``, or a bad value the model reports)."""
    try:
        number = float(value)
    except ValueError:
        return value
    return number if math.isfinite(number) else value


def positive(text: str) -> float:
    """A finite positive number."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"'{text}' must be a positive number")
    return v


def vary(text: str) -> tuple[str, list[float | str]]:
    """``NAME=V1,V2,...`` of ``--vary`` (numbers, or expressions)."""
    name, sep, rest = text.partition("=")
    values = [_number_or_text(v.strip()) for v in rest.split(",") if v.strip()]
    if not sep or not name.strip() or not values:
        raise argparse.ArgumentTypeError(f"expected NAME=V1,V2,..., got '{text}'")
    return name.strip(), values


def model_command(sub: argparse._SubParsersAction, name: str, help: str,
                  scan: str | None = None) -> argparse.ArgumentParser:
    """A command on a model file with ``-p`` overrides (and, with ``scan``, a parameter
    range ``--param NAME --range A B``)."""
    p = sub.add_parser(name, help=help)
    p.add_argument("model", help="model YAML file, or the name of a bundled model "
                                     "(`pwsys models` lists them)")
    if scan is not None:
        p.add_argument("--param", required=True, help=scan)
        p.add_argument("--range", nargs=2, type=float, required=True, metavar=("A", "B"),
                       help="the parameter's values from A to B, in its unit (a sweep "
                            "with B < A runs downwards)")
    add_params(p)
    return p


class _Overrides(argparse.Action):
    """``-p NAME=VALUE``, repeatable; the same name twice is an error, not "the last wins"."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        items = list(getattr(namespace, self.dest, None) or [])
        name, value = values
        for old, before in items:
            if old == name:
                parser.error(f"-p {name} given twice ({name}={before} and {name}={value})")
        items.append(values)
        setattr(namespace, self.dest, items)


def add_params(p: argparse.ArgumentParser) -> None:
    p.add_argument("-p", "--param-value", dest="param_values", action=_Overrides, type=param,
                   default=[], metavar="NAME=VALUE", help="override a parameter (repeatable)")


def add_rerun(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rerun", metavar="FILE.rrd",
                   help="record every transition, state and output for the rerun viewer")
    p.add_argument("--spawn", action="store_true",
                   help="open the rerun viewer and stream to it (needs a display)")


def add_method(p: argparse.ArgumentParser) -> None:
    p.add_argument("--method", choices=SOLVERS,
                   help="solve_ivp method of a non-linear (smoothed) model (default: the "
                        "model's solver, else LSODA)")


def non_negative(text: str) -> int:
    """An integer >= 0."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"'{text}' must be at least 0")
    return v


def add_starts(p: argparse.ArgumentParser) -> None:
    p.add_argument("--starts", type=non_negative, default=OTHER_STARTS, metavar="N",
                   help=f"where the motion does not settle, look for a coexisting stable "
                        f"orbit by Newton from N other starts (default {OTHER_STARTS}; 0: "
                        "not)")


def family(args: argparse.Namespace) -> list[dict[str, float | str]]:
    """The parameter overrides of each curve: ``-p`` values, times ``--vary``'s."""
    base = dict(args.param_values)
    if not args.vary:
        return [base]
    name, values = args.vary
    if name in base:
        raise ParameterError(f"'{name}' is both varied and fixed with -p")
    return [{**base, name: v} for v in values]


def unwritable(path: str | None) -> str:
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


def _identity(path: str) -> tuple:
    """What a path names: the file itself if it exists (links and hard links resolved),
    else its resolved path."""
    real = os.path.realpath(path)
    try:
        st = os.stat(real)
    except OSError:
        return ("path", real)
    return ("file", st.st_dev, st.st_ino)


def output_problem(*paths: str | None, inputs: tuple[str, ...] = ()) -> str:
    """Why the outputs cannot be written as asked ('' if they can): an unwritable place,
    an output that is one of the ``inputs`` (the model file) or another output."""
    for path in paths:
        problem = unwritable(path)
        if problem:
            return f"pwsys: cannot write '{path}': {problem}"
    if sum(p == "-" for p in paths) > 1:
        return "pwsys: only one of --json/--csv may use standard output ('-')"
    files = [p for p in paths if p is not None and p != "-"]
    given = {_identity(p): p for p in inputs}
    seen: dict[tuple, str] = {}
    for path in files:
        who = _identity(path)
        if who in given:
            return (f"pwsys: refusing to write '{path}': it is the input '{given[who]}' "
                    "(it would be overwritten)")
        if who in seen:
            return (f"pwsys: refusing to write '{path}' twice: '{seen[who]}' and '{path}' "
                    "are the same file")
        seen[who] = path
    return ""


PLOT_FORMATS = ("png", "pdf", "svg", "svgz", "eps", "ps", "jpg", "jpeg", "tif", "tiff",
                "webp")


def plot_problem(path: str | None) -> str:
    """Why ``path`` cannot be a plot ('' if it can), checked before a long run."""
    if path is None:
        return ""
    ext = os.path.splitext(path)[1].lstrip(".").lower()
    if ext not in PLOT_FORMATS:
        return (f"pwsys: cannot draw '{path}': plots are {', '.join(PLOT_FORMATS)} files "
                "(chosen by the extension)")
    return ""


def open_output(path: str) -> contextlib.AbstractContextManager[IO[str]]:
    """Standard output for '-', else a file replaced atomically when complete."""
    if path == "-":
        return contextlib.nullcontext(sys.stdout)
    return atomic_open(path)


def human(args: argparse.Namespace) -> IO[str]:
    """Where human-readable results go: stdout, unless stdout carries the JSON/CSV."""
    return sys.stderr if "-" in (getattr(args, "json", None), getattr(args, "csv", None)) \
        else sys.stdout


def fail(message: str) -> int:
    """Print one line to standard error; the bad-input exit code."""
    print(message, file=sys.stderr)
    return EXIT_BAD_INPUT


def unknown_mode(model, mode: str | None) -> None:
    if mode is not None and not model.reach(mode):
        raise ParameterError(f"unknown mode '{mode}' (modes: {', '.join(model.mode_names)})")


def unknown_parameter(model, name: str) -> None:
    if name not in model.parameter_names:
        raise ParameterError(f"unknown parameter '{name}' (parameters: "
                             f"{', '.join(model.parameter_names)})")


STATS = ("max", "min", "mean", "rms")


def stat_header(outputs: list[str], units: Mapping[str, str]) -> list[str]:
    """CSV columns of the statistics of ``outputs``: ``<name>_max`` ... ``<name>_rms``, with
    the unit where the model gives one (``delta2_max [rad]``)."""
    return [with_unit(o, units, f"{o}_{k}") for o in outputs for k in STATS]


def stat_cells(point, outputs: list[str]) -> list[str]:
    """A sweep or branch point's statistics of ``outputs``, exactly (``repr``), NaN if
    missing."""
    return [repr(point.outputs.get(o, {}).get(k, float("nan"))) for o in outputs
            for k in STATS]
