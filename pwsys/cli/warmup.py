"""``pwsys warmup``: compile the kernel now instead of on first use."""

from __future__ import annotations

import argparse
import sys

from ..warmup import PARTS, warmup
from .common import EXIT_OK


def add(sub: argparse._SubParsersAction) -> None:
    wu = sub.add_parser("warmup", help="compile the numba kernel for this machine now "
                                       "(it is kept on disk; otherwise the first run does it)")
    wu.add_argument("--part", choices=PARTS, default="all",
                    help="simulate: what `pwsys simulate` needs; steady: also the steady "
                         "state; all (default): also sweeps")


def run(args: argparse.Namespace) -> int:
    seconds = warmup(args.part, progress=lambda stage: print(f"pwsys: warmup: {stage}",
                                                             file=sys.stderr, flush=True))
    print(f"pwsys: kernel ready ({args.part}) in {seconds:.1f} s", file=sys.stderr)
    return EXIT_OK
