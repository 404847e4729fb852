"""The documentation site builds without a warning (``mkdocs build --strict``): every
page and link resolves, the API reference renders every public docstring, and the
command-line and schema references, the bad-input gallery and the pages of stored
results are generated at build time. What the pages show is what runs: the
getting-started commands, every model and command of the authoring guide (its output
compared with the page's, its results with closed forms) and every example script."""

from __future__ import annotations

import json
import math
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT, run_cli

import pwsys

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
    authoring = (site / "authoring" / "index.html").read_text()
    assert "of the paper is the transitions, row by row" in authoring
    assert "Gamma: I2/(I1 + I2)*Te" in authoring  # the bundled driveline, included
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


# ----------------------------------------------------------------- the authoring guide
AUTHORING = DOCS / "authoring.md"
# The guide's "common mistakes": each a copy of one of its models with one edit, as the
# page describes it in words (file -> model it copies, text replaced, replacement).
MISTAKES = {
    "spring_no_exit.yaml": ("spring", "  free:\n    terminal: true", "  free: {}"),
    "block_typo.yaml": ("block", "direction: falling", "drection: falling"),
    "block_sign.yaml": ("block", "  v: (P - Ff)/m", "  v: (P - Fs*sign(v))/m"),
    "block_colon.yaml": ("block", "description: position (it never enters the equations)",
                         "description: position: it never enters the equations"),
    "block_drift.yaml": ("block", "cyclic: true, ", ""),
}
NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?(?![\w.])")


def yaml_models(page: str) -> dict[str, str]:
    """Every ```yaml block of ``page``: model name -> text (each a complete model)."""
    models = {}
    for text in re.findall(r"^```yaml\n(.*?)^```", page, re.S | re.M):
        name = re.search(r"^model: (\w+)", text, re.M)
        assert name, f"a yaml block that is not a model:\n{text[:200]}"
        models[name.group(1)] = text
    return models


def console_blocks(page: str) -> list[list[tuple[str, str]]]:
    """Every ```console block: its ``$ command`` lines, each with the output shown."""
    blocks = []
    for text in re.findall(r"^```console\n(.*?)^```", page, re.S | re.M):
        steps: list[tuple[str, list[str]]] = []
        for line in text.splitlines():
            if line.startswith("$ "):
                steps.append((line[2:], []))
            else:
                steps[-1][1].append(line)
        blocks.append([(cmd, "\n".join(out)) for cmd, out in steps])
    return blocks


def shown(text: str) -> str:
    """Output as the page shows it: no carriage returns (CSV), no trailing blanks, and
    the path of an installed bundled model as ``…/NAME.yaml``."""
    text = re.sub(r"\(/\S*/(\w+\.yaml)\)", r"(…/\1)", text.replace("\r", ""))
    return "\n".join(line.rstrip() for line in text.strip("\n").splitlines())


def same_output(actual: str, expected: str) -> bool:
    """Equal text, numbers equal to 1e-6 relative or 1e-9 absolute (last digits of
    rounding-level values such as a Newton residual may differ between machines)."""
    a_text, e_text = NUMBER.split(actual), NUMBER.split(expected)
    a_num, e_num = NUMBER.findall(actual), NUMBER.findall(expected)
    return a_text == e_text and len(a_num) == len(e_num) and all(
        math.isclose(float(a), float(e), rel_tol=1e-6, abs_tol=1e-9)
        for a, e in zip(a_num, e_num, strict=True))


def run_console(capsys, steps: list[tuple[str, str]]) -> list[tuple[str, str, int]]:
    """Run a console block's commands in this process, in the current directory: each
    command, what it printed (standard output, then standard error) and its exit code.
    ``echo $?`` prints the last exit code; every other command is a ``pwsys`` one."""
    done: list[tuple[str, str, int]] = []
    rc = 0
    for cmd, _ in steps:
        if cmd == "echo $?":
            done.append((cmd, str(rc), 0))
            continue
        argv = shlex.split(cmd)
        assert argv[0] == "pwsys", cmd
        rc, out, err = run_cli(capsys, *argv[1:])
        done.append((cmd, shown(out + err), rc))
    return done


def write_models(page: str, where: Path) -> dict[str, Path]:
    """The page's models and the mistakes made in copies of them, written to ``where``."""
    models = yaml_models(page)
    files = {}
    for name, text in models.items():
        assert f"`{name}.yaml`" in page, f"the page never names the file {name}.yaml"
        files[name] = where / f"{name}.yaml"
        files[name].write_text(text, encoding="utf-8")
    for file, (name, old, new) in MISTAKES.items():
        assert old in models[name] and file in page, file
        (where / file).write_text(models[name].replace(old, new, 1), encoding="utf-8")
    return files


def test_the_authoring_guide_shows_what_its_commands_print(
        tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every model of the guide is written to a file and every command of its console
    blocks runs, in order, as written (in this process): it prints what the page shows
    after it, and exits 0 unless the page shows ``echo $?``."""
    page = AUTHORING.read_text(encoding="utf-8")
    assert "<!-- pwsys:include models/driveline.yaml -->" in page
    write_models(page, tmp_path)
    monkeypatch.chdir(tmp_path)
    blocks = console_blocks(page)
    assert len(blocks) >= 8
    for steps in blocks:
        for k, ((cmd, expected), (_, actual, rc)) in enumerate(
                zip(steps, run_console(capsys, steps), strict=True)):
            assert same_output(actual, shown(expected)), f"$ {cmd}\n{actual}"
            if k + 1 == len(steps) or steps[k + 1][0] != "echo $?":
                assert rc == 0, f"$ {cmd} exited {rc}\n{actual}"


def _run_json(capsys, tmp_path: Path, model: Path, *args: object) -> dict:
    out = tmp_path / f"{model.stem}-run.json"
    rc, _, err = run_cli(capsys, "simulate", model, *args, "--json", out)
    assert rc == 0, err
    return json.loads(out.read_text())


def test_the_authoring_guide_models_against_closed_forms(tmp_path: Path, capsys) -> None:
    """The guide's models, checked and simulated through the command line: the spring
    against ``x0 cos(w t)``; the block's slip phases against their closed form, the
    friction force within ``Fs`` in stick, a slip at constant push quadratic in t; the
    ball's bounce times against the geometric series."""
    files = write_models(AUTHORING.read_text(encoding="utf-8"), tmp_path)
    for path in files.values():
        rc, out, _ = run_cli(capsys, "check", path)
        assert rc == 0 and out.rstrip().endswith("OK")

    run = _run_json(capsys, tmp_path, files["spring"], "--t-end", 10, "--dt-out", 0.01)
    p = run["parameters"]
    t, x = np.array(run["samples"]["t"]), np.array(run["samples"]["x"])
    assert len(t) == 1001 and not run["transitions"]
    assert np.max(np.abs(x - p["x0"] * np.cos(np.sqrt(p["k"] / p["m"]) * t))) < 1e-10

    run = _run_json(capsys, tmp_path, files["block"], "--t-end", 3, "--dt-out", 1e-3)
    p, s = run["parameters"], run["samples"]
    w = 2 * np.pi * p["f"]
    t, v, mode, ff = (np.array(s[k]) for k in ("t", "v", "mode", "Ff"))
    push = p["P0"] + p["P1"] * np.sin(w * t)
    stick = mode == "stick"
    assert stick.any() and np.all(np.abs(ff[stick]) <= p["Fs"] + 1e-12)
    assert np.allclose(ff[stick], push[stick], rtol=0, atol=1e-12)
    trs = run["transitions"]
    assert abs(trs[0]["t"] - 1 / 12) < 1e-12 and trs[0]["target"] == "slip_pos"
    for start, end in zip(trs, trs[1:], strict=False):
        if start["target"] != "slip_pos":
            continue
        t1, inside = start["t"], (t > start["t"]) & (t < end["t"])
        closed = ((p["P0"] - p["Fs"]) * (t[inside] - t1)
                  + p["P1"] / w * (np.cos(w * t1) - np.cos(w * t[inside]))) / p["m"]
        assert inside.sum() > 100 and np.max(np.abs(v[inside] - closed)) < 1e-10

    model = pwsys.load(files["block"])  # sliding at v0 under a constant push
    v0 = 1.0
    slide = pwsys.simulate(model, 1.0, params={"P1": 0}, mode="slip_pos",
                           x0={"x": 0.0, "v": v0}, dt_out=1e-3)
    decel = (p["Fs"] - p["P0"]) / p["m"]
    t_stop = v0 / decel
    assert [(tr.source, tr.target) for tr in slide.transitions] == [("slip_pos", "stick")]
    assert abs(slide.transitions[0].t - t_stop) < 1e-12
    t = slide.t
    closed = np.where(t < t_stop, v0 * t - decel * t**2 / 2, v0 * t_stop / 2)
    assert np.max(np.abs(slide["x"] - closed)) < 1e-10

    run = _run_json(capsys, tmp_path, files["ball"], "--t-end", 5)
    p = run["parameters"]
    t1, e = math.sqrt(2 * p["h"] / p["g"]), p["e"]
    bounces = [tr["t"] for tr in run["transitions"] if tr["name"] == "bounce"]
    series = [t1 * (1 + 2 * sum(e**j for j in range(1, n))) for n in range(1, 29)]
    assert len(bounces) == 28 and np.max(np.abs(np.array(bounces) - series)) < 1e-10
    assert run["transitions"][-1]["name"] == "land"


# ----------------------------------------------------------------- the examples
EXAMPLES = sorted((DOCS / "examples").glob("*.md"))


@pytest.mark.parametrize("page", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_an_example_prints_what_its_page_shows(page: Path, tmp_path: Path, capsys,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """The script a page includes runs (as ``python SCRIPT``, in an empty directory, in
    this process) and prints what the page shows after "It prints"; the sweep writes its
    figure."""
    import runpy

    text = page.read_text(encoding="utf-8")
    script = re.search(r"<!-- pwsys:include (docs/examples/\w+\.py) -->", text).group(1)
    expected = re.search(r"It prints.*?\n```text\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    runpy.run_path(str(ROOT / script), run_name="__main__")
    printed = capsys.readouterr().out
    assert same_output(shown(printed), shown(expected)), printed
    for figure in re.findall(r"!\[[^]]*\]\((\w+\.png)\)", text):
        assert (tmp_path / figure).stat().st_size > 10_000, figure
        assert (page.parent / figure).is_file(), figure
