"""``pwsys check``: validate a model file and summarise it."""

from __future__ import annotations

import argparse

from ..spec import load
from .common import EXIT_OK


def add(sub: argparse._SubParsersAction) -> None:
    c = sub.add_parser("check", help="validate a model file and summarise it")
    c.add_argument("model", help="model YAML file")


def run(args: argparse.Namespace) -> int:
    print(load(args.model).summary())
    print("OK")
    return EXIT_OK
