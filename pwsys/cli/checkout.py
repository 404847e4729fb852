"""``pwsys validate`` and ``pwsys bench``: suites that live in a source checkout.

The validation suite and the benchmarks are not installed with the package
(they read the repository's models and write figures). These commands find a
checkout (``--suite DIR`` or the current directory) and run its entry point,
``python -m validation`` or ``python -m validation.benchmarks``, there, as a
separate program using this installed pwsys; without a checkout they say so.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

from .common import fail, unwritable


def add(sub: argparse._SubParsersAction) -> None:
    v = sub.add_parser("validate", help="run the validation suite of a source checkout "
                                        "(python -m validation there)")
    v.add_argument("--out", default="validation-report", metavar="DIR",
                   help="where report.md and the figures go (default validation-report/)")
    v.add_argument("--case", action="append", dest="cases", default=[], metavar="NAME",
                   help="run only this case (repeatable)")
    v.add_argument("--suite", metavar="DIR",
                   help="the repository root holding validation/ (default: the current "
                        "directory)")
    bn = sub.add_parser("bench", help="run the benchmarks of a source checkout "
                                      "(python -m validation.benchmarks there)")
    bn.add_argument("--quick", action="store_true", help="a smoke run in well under a minute")
    bn.add_argument("--json", metavar="PATH",
                    help="results as JSON (default validation-report/bench.json; '-' for "
                         "stdout)")
    bn.add_argument("--suite", metavar="DIR",
                    help="the repository root holding validation/ (default: the current "
                         "directory)")


def _root(args: argparse.Namespace, entry: str) -> str | None:
    root = os.path.abspath(args.suite or os.getcwd())
    return root if os.path.isfile(os.path.join(root, *entry.split("/"))) else None


def _missing(command: str, module: str, args: argparse.Namespace) -> int:
    where = f"'{os.path.abspath(args.suite)}'" if args.suite else "the current directory"
    return fail(f"pwsys {command}: no source checkout in {where} ({module} is part of the "
                "repository, not of the installed package); run it from the repository root "
                "or give --suite DIR")


def run_validate(args: argparse.Namespace) -> int:
    root = _root(args, "validation/__main__.py")
    if root is None:
        return _missing("validate", "validation/", args)
    out = os.path.abspath(args.out)
    problem = unwritable(os.path.join(out, "report.md")) if os.path.isdir(out) else \
        unwritable(out)
    if problem:
        return fail(f"pwsys: cannot write '{args.out}': {problem}")
    cmd = [sys.executable, "-m", "validation", out]
    for case in args.cases:
        cmd += ["--case", case]
    return subprocess.run(cmd, cwd=root, check=False).returncode


def run_bench(args: argparse.Namespace) -> int:
    root = _root(args, "validation/benchmarks/__main__.py")
    if root is None:
        return _missing("bench", "validation/benchmarks", args)
    cmd = [sys.executable, "-m", "validation.benchmarks"] + (["--quick"] if args.quick else [])
    if args.json:
        cmd += ["--json", args.json if args.json == "-" else os.path.abspath(args.json)]
    return subprocess.run(cmd, cwd=root, check=False).returncode
