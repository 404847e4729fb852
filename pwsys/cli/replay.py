"""``pwsys replay``: open a recording in the rerun viewer."""

from __future__ import annotations

import argparse


def add(sub: argparse._SubParsersAction) -> None:
    r = sub.add_parser("replay", help="open a .rrd recording in the rerun viewer")
    r.add_argument("file", help="a recording written with --rerun")


def run(args: argparse.Namespace) -> int:
    from ..outputs.rerun_sink import replay

    return int(replay(args.file))
