"""The ``pwsys`` command: argument parsing and printing only, one module per command.

Exit codes: 0 success, 2 a bad model file or bad arguments (one
``FILE:LINE: message`` line per problem, no traceback), 3 a run that stopped
early (event loop, Zeno behaviour, ``max_events``; the results up to that
point are still written).
"""

from __future__ import annotations

import argparse
import re
import signal
import sys
import threading
from collections.abc import Callable, Sequence

from .. import __version__
from ..errors import ModelError, ParameterError, PwsysError, SimulationError
from ..spec.library import model_path
from . import (
    boundaries,
    check,
    checkout,
    continuation,
    models,
    regimes,
    replay,
    simulate,
    steady,
    sweep,
    warmup,
)
from .common import EXIT_BAD_INPUT, EXIT_OK, EXIT_STOPPED, Parser

__all__ = ["EXIT_BAD_INPUT", "EXIT_OK", "EXIT_STOPPED", "build_parser", "main"]

_COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "check": check.run, "simulate": simulate.run, "steady": steady.run, "sweep": sweep.run,
    "boundaries": boundaries.run, "continue": continuation.run, "regimes": regimes.run,
    "replay": replay.run, "models": models.run,
    "warmup": warmup.run,
    "validate": checkout.run_validate, "bench": checkout.run_bench,
}


def build_parser() -> argparse.ArgumentParser:
    """The ``pwsys`` argument parser."""
    p = Parser(prog="pwsys", description="Piecewise-linear hybrid systems: exact "
                                         "transitions from YAML models.")
    p.add_argument("--version", action="version", version=f"pwsys {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in (check, simulate, steady, sweep, continuation, regimes, boundaries, replay,
                   models, checkout, warmup):
        module.add(sub)
    return p


def _terminated(signum: int, frame: object) -> None:
    # SIGTERM unwinds like Ctrl-C: partial outputs and temporary files are cleaned up,
    # checkpoints kept.
    raise SystemExit(128 + signum)


_CONTROL = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f]")


class _Escaped:
    """A text stream that prints control characters as escapes (``\\x1b``): text from a
    model file (a description, a unit) cannot act on the user's terminal."""

    def __init__(self, raw):
        self._raw = raw

    def write(self, text: str) -> int:
        return self._raw.write(_CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text))

    def __getattr__(self, name: str):
        return getattr(self._raw, name)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pwsys`` command; returns the exit code."""
    streams = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _Escaped(sys.stdout), _Escaped(sys.stderr)
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        return _run(build_parser().parse_args(argv))
    finally:
        sys.stdout, sys.stderr = streams
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run(args: argparse.Namespace) -> int:
    try:
        if isinstance(getattr(args, "model", None), str):
            args.model = model_path(args.model)  # a bundled model's name: its file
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
    except OSError as exc:  # a full disk, a vanished directory: one line, not a traceback
        where = f": '{exc.filename}'" if exc.filename else ""
        print(f"pwsys: cannot write or read{where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
