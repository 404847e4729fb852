"""``pwsys validate``/``pwsys bench`` (suites of a source checkout) and ``pwsys warmup``.

The installed command never imports from a source tree: with a checkout it runs
the checkout's own entry point as a separate program; without one it says so
in one line and exits 2.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pwsys.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("command", ["validate", "bench"])
def test_without_a_checkout_says_so(capsys, tmp_path: Path, monkeypatch,
                                    command: str) -> None:
    monkeypatch.chdir(tmp_path)
    rc = main([command])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and "no source checkout" in err and "--suite" in err, err
    rc = main([command, "--suite", str(tmp_path / "nosuch")])
    err = capsys.readouterr().err
    assert rc == 2 and "nosuch" in err


def test_warmup_command(capsys) -> None:
    assert main(["warmup", "--part", "simulate"]) == 0
    assert "kernel ready (simulate)" in capsys.readouterr().err


@pytest.fixture
def checkout(tmp_path: Path) -> Path:
    """A copy of the checkout's suites and models (nothing is written into the checkout)."""
    root = tmp_path / "checkout"
    ignore = shutil.ignore_patterns("__pycache__", "validation-report")
    shutil.copytree(ROOT / "validation", root / "validation", ignore=ignore)
    shutil.copytree(ROOT / "models", root / "models", ignore=ignore)
    return root


@pytest.mark.slow
@pytest.mark.subprocess
def test_bench_quick_from_a_checkout(checkout: Path, tmp_path: Path) -> None:
    js = tmp_path / "bench.json"
    res = subprocess.run([sys.executable, "-P", "-m", "pwsys", "bench", "--quick", "--json",
                          str(js), "--suite", str(checkout)],
                         capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    doc = json.loads(js.read_text())
    assert doc["machine"]["cores"] >= 1
    assert doc["machine"]["date"].endswith("+00:00")  # when it ran, in UTC
    assert "Traceback" not in res.stderr
