"""``pwsys check``: validate a model file and summarise it."""

from __future__ import annotations

import argparse
import sys

from ..spec import load
from .common import EXIT_OK


def add(sub: argparse._SubParsersAction) -> None:
    c = sub.add_parser("check", help="validate a model file and summarise it")
    c.add_argument("model", help="model YAML file, or the name of a bundled model "
                                     "(`pwsys models` lists them)")
    c.add_argument("--all", action="store_true",
                   help="composed models: generate and check every reachable combination of "
                        "the elements' modes (runs generate the ones they reach; this may "
                        "take long for many elements)")


def run(args: argparse.Namespace) -> int:
    model = load(args.model)
    if args.all:
        model.explore_all()
    print(model.summary())
    for line in model.idle_guards():
        print(f"{args.model}: warning: {line}", file=sys.stderr)
    print("OK")
    return EXIT_OK

