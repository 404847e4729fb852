"""The documentation site builds without a warning (``mkdocs build --strict``): every
page and link resolves, the API reference renders every public docstring, and the
command-line and schema references, the bad-input gallery and the pages of stored
results are generated at build time. The getting-started commands run as written."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import ROOT, run_cli

pytestmark = pytest.mark.slow
DOCS = ROOT / "docs"


@pytest.mark.subprocess
def test_the_docs_build_strictly(tmp_path: Path) -> None:
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings")
    site = tmp_path / "site"
    res = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f",
                          str(ROOT / "mkdocs.yml"), "-d", str(site)],
                         capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "WARNING" not in res.stderr, res.stderr[-3000:]
    cli = (site / "reference" / "cli" / "index.html").read_text()
    for command in ("simulate", "steady", "sweep", "continue", "regimes", "models"):
        assert f"pwsys {command}" in cli, command
    api = (site / "reference" / "api" / "index.html").read_text()
    assert "steady_state" in api and "to_pandas" in api
    schema = (site / "reference" / "model-schema" / "index.html").read_text()
    assert "model_outputs" in schema
    gallery = (site / "bad-input" / "index.html").read_text()
    corpus = sorted((ROOT / "tests" / "bad_models").glob("*.yaml"))
    assert all(f"pwsys check tests/bad_models/{p.name}" in gallery for p in corpus)
    assert "misspelled_key.yaml:48: unknown key 'drection'" in gallery
    for page, marker in (("validation", "pwsys validate"), ("performance", "pwsys bench")):
        html = (site / page / "index.html").read_text()
        assert "pwsys:" not in html, page  # every marker replaced
        assert "written 20" in html or "No stored" in html, page
        assert marker in html


def test_the_getting_started_commands_run_as_written(tmp_path: Path, capsys,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """Every command of the getting-started page's first block (but the install), as
    written, in an empty directory (through ``pwsys.cli.main``, the console script's
    entry point): exit 0 and the files they name."""
    page = (ROOT / "docs" / "index.md").read_text(encoding="utf-8")
    block = re.search(r"```\n(.*?)```", page, re.S).group(1)
    commands = [line.split("#")[0].strip() for line in block.splitlines()]
    commands = [c for c in commands if c and not c.startswith("pip ")]
    assert len(commands) >= 4 and all(c.startswith("pwsys ") for c in commands)
    monkeypatch.chdir(tmp_path)
    for command in commands:
        rc, out, err = run_cli(capsys, *shlex.split(command)[1:])
        assert rc == 0, (command, err[-2000:])
    for name in ("run.json", "sweep.png", "sweep.csv"):
        assert (tmp_path / name).stat().st_size > 0, name

