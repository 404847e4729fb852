"""The ``pwsys`` command: argument parsing and printing only, one module per command.

Exit codes: 0 success, 2 a bad model file or bad arguments (one
``FILE:LINE: message`` line per problem, no traceback), 3 a run that stopped
early (event loop, Zeno behaviour, ``max_events``; the results up to that
point are still written).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

from .. import __version__
from ..errors import ModelError, ParameterError, PwsysError, SimulationError
from . import boundaries, check, checkout, replay, simulate, steady, sweep, warmup
from .common import EXIT_BAD_INPUT, EXIT_OK, EXIT_STOPPED, Parser

__all__ = ["EXIT_BAD_INPUT", "EXIT_OK", "EXIT_STOPPED", "build_parser", "main"]

_COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "check": check.run, "simulate": simulate.run, "steady": steady.run, "sweep": sweep.run,
    "boundaries": boundaries.run, "replay": replay.run, "warmup": warmup.run,
    "validate": checkout.run_validate, "bench": checkout.run_bench,
}


def build_parser() -> argparse.ArgumentParser:
    """The ``pwsys`` argument parser."""
    p = Parser(prog="pwsys", description="Piecewise-linear hybrid systems: exact "
                                         "transitions from YAML models.")
    p.add_argument("--version", action="version", version=f"pwsys {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in (check, simulate, steady, sweep, boundaries, replay, checkout, warmup):
        module.add(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pwsys`` command; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return _COMMANDS[args.command](args)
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
    except PwsysError as exc:
        print(f"pwsys: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("pwsys: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `pwsys simulate ... --json - | head`
        sys.stderr.close()
        return EXIT_OK
