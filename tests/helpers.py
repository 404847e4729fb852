"""Paths and models shared by the test modules (loaded once per session)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import pwsys

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
TESTS = ROOT / "tests"
# Set by conftest's session start: whether pwsys.warmup() ran and whether it compiled.
SESSION: dict[str, bool] = {"warmed_up": False, "compiled_at_start": False}


@cache
def load_model(name: str) -> pwsys.CompiledModel:
    """``models/<name>.yaml``, or a path relative to the checkout, loaded once."""
    path = MODELS / f"{name}.yaml" if "/" not in name else ROOT / name
    return pwsys.load(path)


def run_cli(capsys, *argv: object) -> tuple[int, str, str]:
    """``pwsys ARGV...`` in this process: exit code, stdout and stderr (argparse's exits
    included)."""
    from pwsys import cli

    capsys.readouterr()
    try:
        rc = cli.main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else 1
    out, err = capsys.readouterr()
    return rc, out, err
