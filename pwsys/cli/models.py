"""``pwsys models``: the bundled models, which every command takes by name."""

from __future__ import annotations

import argparse
import os
import textwrap

from ..outputs.export import write_json
from ..spec.library import catalogue
from .common import EXIT_OK, fail, human, open_output, output_problem


def add(sub: argparse._SubParsersAction) -> None:
    m = sub.add_parser("models", help="list the bundled models (every command takes one by "
                                      "name, e.g. `pwsys simulate driveline`)")
    m.add_argument("--json", metavar="FILE", help="the list as JSON ('-' for stdout)")


def run(args: argparse.Namespace) -> int:
    problem = output_problem(args.json)
    if problem:
        return fail(problem)
    models = catalogue()
    out = human(args)
    width = max(len(m["name"]) for m in models) + 2
    for m in models:
        lines = textwrap.wrap(m["description"], 96 - width) or [""]
        print(f"{m['name']:<{width}}{lines[0]}", file=out)
        for line in lines[1:]:
            print(" " * width + line, file=out)
    folder = os.path.dirname(models[0]["file"]) if models else ""
    print(f"({len(models)} models in {folder}; e.g. `pwsys check {models[0]['name']}`, "
          f"`pwsys.load(\"{models[0]['name']}\")`)", file=out)
    if args.json:
        with open_output(args.json) as fh:
            write_json({"models": models}, fh)
    return EXIT_OK
