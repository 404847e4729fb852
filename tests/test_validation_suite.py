"""The validation suite (``python -m validation``) runs end to end on a fast case.

``validation`` is not an installed package: it is copied with ``models/`` into a
temporary directory and run there as a program with this interpreter
(``sys.executable -m validation OUT --case eq09_pure_stick``), importing the
installed pwsys. Checked: exit code 0, the one-line summary on stdout, progress
on stderr, the figure (a PNG) and ``report.md`` with one PASS row per check of
the case. Nothing is written into the checkout.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import ROOT

CASE = "eq09_pure_stick"
HEADER = "| case | figure | metric | threshold | measured | PASS/FAIL |"

pytestmark = [pytest.mark.slow, pytest.mark.subprocess]


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("validation_run")
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(ROOT / "validation", root / "validation", ignore=ignore)
    shutil.copytree(ROOT / "models", root / "models", ignore=ignore)
    return root


def run(workdir: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run([sys.executable, "-m", "validation", *args], cwd=workdir, env=env,
                          capture_output=True, text=True, timeout=600, check=False)


def rows(report: str) -> list[list[str]]:
    """The check rows of the report's main table, as lists of cells."""
    lines = report.splitlines()
    start = lines.index(HEADER) + 2
    out = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        out.append([c.strip() for c in line.strip("|").split(" | ")])
    return out


def test_a_fast_case_writes_its_report_and_figure(workdir: Path) -> None:
    res = run(workdir, "out", "--case", CASE)
    assert res.returncode == 0, res.stdout + res.stderr
    assert res.stdout.count("\n") == 1 and "0 FAIL" in res.stdout  # one-line summary
    assert f"{CASE}:" in res.stderr  # progress per case on stderr
    out = workdir / "out"
    assert (out / f"{CASE}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "Total time " in report
    table = rows(report)
    assert len(table) >= 5 and {r[0] for r in table} == {CASE}
    assert all(len(r) == 6 and r[5] == "PASS" for r in table), table
    assert all(r[1] == f"[{CASE}.png]({CASE}.png)" for r in table)


DEVIATIONS = """
from validation.registry import Case, Check
from validation.suite import CaseResult, _counts, report_markdown

case = Case("demo", 1, "demo", lambda path: [])
ok = Check("a", "= 1", "1", True)
dev = Check("b", "non-increasing", "[1, 2]", False).documented("the paper's words")
dev_holds = Check("c", "non-increasing", "[2, 1]", True).documented("the paper's words")
bad = Check("d", "= 0", "1", False)
only_dev = CaseResult(case, [ok, dev, dev_holds])
assert (dev.verdict, dev_holds.verdict, bad.verdict) == ("DEVIATION", "PASS", "FAIL")
assert only_dev.passed and only_dev.verdict == "PASS (1 documented deviation)"
assert _counts([only_dev]) == (3, 2, 1, 0)
assert not CaseResult(case, [ok, dev, bad]).passed
report = report_markdown([only_dev], 1.0)
assert "2 PASS, 0 FAIL, 1 DEVIATION" in report and "| DEVIATION |" in report
assert "* `demo`, b: the paper's words" in report
print("ok")
"""


def test_a_documented_deviation_is_reported_and_does_not_fail(workdir: Path) -> None:
    """A claim of the paper the model does not bear out (documented with its reason) is a
    DEVIATION row, listed under the table, and leaves the exit code 0; an undocumented
    failure is a FAIL; a documented claim that comes to hold is a PASS."""
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONDONTWRITEBYTECODE="1")
    res = subprocess.run([sys.executable, "-c", DEVIATIONS], cwd=workdir, env=env,
                         capture_output=True, text=True, timeout=300, check=False)
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stdout + res.stderr
