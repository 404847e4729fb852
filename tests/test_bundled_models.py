"""The bundled models ship with the package: listed by ``pwsys models``, taken by name by
``pwsys.load`` and every command, from any directory."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers import MODELS, run_cli

import pwsys


def test_every_model_file_is_bundled_and_described() -> None:
    files = {p.stem: p for p in MODELS.glob("*.yaml")}
    bundled = pwsys.bundled_models()
    assert set(bundled) == set(files) and len(files) >= 7
    for name, path in bundled.items():
        assert path.read_bytes() == files[name].read_bytes()


@pytest.mark.parametrize("name", ["driveline", "driveline.yaml"])
def test_a_bundled_model_loads_by_name_from_anywhere(name: str, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    by_name = pwsys.load(name)
    assert by_name.fingerprint == pwsys.load(MODELS / "driveline.yaml").fingerprint


def test_a_file_of_that_name_wins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "driveline").write_text((MODELS / "impact.yaml").read_text())
    assert pwsys.load("driveline").name == "impact"


def test_an_unknown_name_lists_the_bundled_models(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(pwsys.ModelError, match="no bundled model of that name .*driveline"):
        pwsys.load("drivelin")
    with pytest.raises(pwsys.ModelError, match="No such file or directory"):
        pwsys.load("sub/drivelin.yaml")  # a path is never taken for a name


def test_pwsys_models_lists_them(capsys) -> None:
    rc, out, err = run_cli(capsys, "models")
    assert rc == 0, err
    for name in pwsys.bundled_models():
        assert any(line.startswith(name + " ") for line in out.splitlines()), name
    rc, out, err = run_cli(capsys, "models", "--json", "-")
    assert rc == 0, err
    doc = json.loads(out)
    assert [m["name"] for m in doc["models"]] == list(pwsys.bundled_models())
    assert all(m["description"] and Path(m["file"]).is_file() for m in doc["models"])


def test_commands_take_a_bundled_model_by_name(capsys, tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    rc, out, err = run_cli(capsys, "simulate", "driveline", "-p", "f=7", "--t-end", "0.2",
                           "--json", "run.json")
    assert rc == 0, err
    assert json.loads((tmp_path / "run.json").read_text())["model"] == "driveline"
    rc, out, err = run_cli(capsys, "check", "clearance")
    assert rc == 0 and out.rstrip().endswith("OK"), err
    # The bundled file is an input like any other: never overwritten by an output.
    target = pwsys.bundled_models()["impact"]
    before = target.read_bytes()
    rc, out, err = run_cli(capsys, "simulate", "impact", "--t-end", "0.1", "--json",
                           str(target))
    assert rc == 2 and target.read_bytes() == before
    rc, out, err = run_cli(capsys, "check", "no_such_model")
    assert rc == 2 and "bundled: " in err and "Traceback" not in err


def test_every_package_is_installed() -> None:
    """pyproject lists the packages by hand (the models map from the top-level folder):
    a sub-package missing from the list would be missing from the wheel."""
    import tomllib

    from helpers import ROOT

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "pwsys").rglob(
        "__init__.py")}
    assert found | {"pwsys.models"} == listed
