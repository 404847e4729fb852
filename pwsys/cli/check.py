"""``pwsys check``: validate a model file and summarise it."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ..errors import PwsysError
from ..spec import load
from .common import EXIT_OK


def add(sub: argparse._SubParsersAction) -> None:
    c = sub.add_parser("check", help="validate a model file and summarise it")
    c.add_argument("model", help="model YAML file")


def run(args: argparse.Namespace) -> int:
    model = load(args.model)
    print(model.summary())
    for line in idle_guards(model):
        print(f"{args.model}: warning: {line}", file=sys.stderr)
    print("OK")
    return EXIT_OK


def idle_guards(model) -> list[str]:
    """Guards that are identically zero at the default parameters: they never fire."""
    try:
        nm = model.numeric()
    except PwsysError:
        return []  # (defaults that break a bound are reported at first use)
    st = nm.structure
    out = []
    for m, name in enumerate(st.mode_names):
        for g in range(int(st.n_guards[m])):
            if not np.any(nm.guards[0, m, g]):
                out.append(f"guard '{st.guard_text[m][g]}' of mode {name} is identically "
                           "zero at the default parameters: its transitions never fire")
    return out
