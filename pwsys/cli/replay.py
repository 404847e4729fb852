"""``pwsys replay``: open a recording in the rerun viewer (a window, or the web viewer)."""

from __future__ import annotations

import argparse

from ..core.options import WEB_VIEWER_PORT


def add(sub: argparse._SubParsersAction) -> None:
    r = sub.add_parser("replay", help="open a .rrd recording in the rerun viewer")
    r.add_argument("file", help="a recording written with --rerun")
    r.add_argument("--web", action="store_true",
                   help="serve the web viewer instead of opening a window (no display "
                        "needed: open http://localhost:PORT in a browser, e.g. through an "
                        "SSH tunnel)")
    r.add_argument("--port", type=int, default=WEB_VIEWER_PORT,
                   help=f"the web viewer's HTTP port (default {WEB_VIEWER_PORT})")


def run(args: argparse.Namespace) -> int:
    from ..outputs.rerun_sink import replay

    return int(replay(args.file, web=args.web, port=args.port))
