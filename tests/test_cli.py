"""The ``pwsys`` command line on the reference model and on bad arguments.

Contract: ``pwsys check MODEL`` prints a summary and exits 0 for a good model;
``pwsys simulate MODEL --t-end T [-p NAME=VALUE] [--dt-out DT] [--json FILE|-]
[--csv FILE]`` exits 0 on success and 2 on bad models or bad arguments
(unknown parameter name, non-finite value, a value breaking ``positive: true``),
with a clear one-line message on stderr and no traceback; ``--json -`` puts
only the JSON document on stdout; ``python -m pwsys`` is the same as ``pwsys``.
"""

from __future__ import annotations

import csv
import json
import math
import os
import resource
import shutil
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import pytest

import pwsys
from pwsys import cli

ROOT = Path(__file__).resolve().parents[1]
DRIVELINE = str(ROOT / "models" / "driveline.yaml")
BLOCK = Path(__file__).resolve().parent / "good_models" / "block.yaml"
MODES = ("stick", "slip_pos", "slip_neg")
STATES = ("delta1", "delta1_dot", "delta2", "delta2_dot")
OUTPUTS = ("Tf", "Te")
MARKER = "pwsys_injection_marker"


@dataclass
class Result:
    rc: int | None
    out: str
    err: str


def run_main(capsys: pytest.CaptureFixture[str], *argv: str) -> Result:
    """``pwsys.cli.main`` in-process; an escaping exception becomes a traceback on stderr."""
    capsys.readouterr()
    try:
        rc = cli.main(list(argv))
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else 1
    except Exception:
        sys.stderr.write(traceback.format_exc())
        rc = 1
    out, err = capsys.readouterr()
    return Result(rc, out, err)


def run_subprocess(*argv: str, cwd: Path | str = ROOT, timeout: float = 60,
                   preexec=None, exe: list[str] | None = None,
                   module: str = "pwsys") -> Result:
    """The installed command in a new process (``-P``: the checkout in ``cwd`` is not
    imported in place of the installed package)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    cmd = (exe or [sys.executable, "-P", "-m", module]) + list(argv)
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env,
                       preexec_fn=preexec)
    return Result(p.returncode, p.stdout, p.stderr)


def show(res: Result) -> str:
    return f"exit code {res.rc}\n--- stdout\n{res.out[:3000]}\n--- stderr\n{res.err[:3000]}"


def assert_clean_refusal(res: Result, *expects: str) -> None:
    """Exit 2, no traceback, nothing on stdout, a one-line message naming ``expects``."""
    assert res.rc == 2, show(res)
    assert "Traceback" not in res.out + res.err, show(res)
    assert res.out == "", show(res)
    assert res.err.strip(), show(res)
    for e in expects:
        assert e in res.err, show(res)


# ------------------------------------------------------------------------- check
def test_check_reference_model(capsys):
    res = run_main(capsys, "check", DRIVELINE)
    assert res.rc == 0, show(res)
    assert "Traceback" not in res.out + res.err
    assert "modes (3)" in res.out and "transitions (6)" in res.out, res.out
    for mode in MODES:
        assert mode in res.out
    assert res.out.count("->") == 6, res.out  # one summary line per transition
    assert res.out.rstrip().endswith("OK")


def test_check_via_python_dash_m():
    res = run_subprocess("check", "models/driveline.yaml")
    assert res.rc == 0, show(res)
    assert "modes (3), transitions (6)" in res.out
    assert "Traceback" not in res.err


def test_check_via_python_dash_m_pwsys_cli():
    # ``python -m pwsys.cli`` once failed with NameError: its __main__ block ran before the
    # functions it calls were defined.
    res = run_subprocess("check", "models/driveline.yaml", module="pwsys.cli")
    assert res.rc == 0, show(res)
    assert "modes (3), transitions (6)" in res.out and res.out.rstrip().endswith("OK")
    assert "Traceback" not in res.err


def test_check_via_console_script():
    exe = shutil.which("pwsys")
    if exe is None:
        pytest.skip("the pwsys console script is not on PATH")
    res = run_subprocess("check", "models/driveline.yaml", exe=[exe])
    assert res.rc == 0, show(res)
    assert "modes (3), transitions (6)" in res.out


# ---------------------------------------------------------------------- simulate
@pytest.fixture(scope="module")
def json_run(tmp_path_factory) -> tuple[Result, dict]:
    """One run of the reference model to a JSON file (shared by the tests below)."""
    out = tmp_path_factory.mktemp("json") / "run.json"
    res = run_subprocess("simulate", DRIVELINE, "-p", "f=7", "--t-end", "2",
                         "--dt-out", "0.001", "--json", str(out))
    assert res.rc == 0, show(res)
    return res, json.loads(out.read_text(encoding="utf-8"))


def test_simulate_json_document(json_run):
    res, doc = json_run
    assert "Traceback" not in res.err
    assert res.out == "", "with --json FILE nothing belongs on stdout"
    assert {"model", "parameters", "transitions", "samples"} <= set(doc)
    assert doc["pwsys"] == {"version": pwsys.__version__, "format": 2}  # what wrote it
    assert doc["model"] == "driveline"
    assert doc["parameters"]["f"] == 7


def test_simulate_json_transitions(json_run):
    _, doc = json_run
    trs = doc["transitions"]
    assert trs, "the driveline at f = 7 Hz sticks and slips"
    times = [tr["t"] for tr in trs]
    assert times == sorted(times) and 0 <= times[0] and times[-1] <= 2
    for tr in trs:
        # the names of pwsys.Transition's fields, as in recordings
        assert {"t", "source", "target", "state_before", "state_after"} <= set(tr), tr
        assert tr["source"] in MODES and tr["target"] in MODES and tr["source"] != tr["target"]
        assert set(tr["state_after"]) == set(STATES) == set(tr["state_before"])
    for a, b in zip(trs, trs[1:], strict=False):
        assert a["target"] == b["source"], "transitions must chain"
    assert trs[0]["source"] == "stick"  # the initial mode


def test_simulate_json_samples(json_run):
    _, doc = json_run
    s = doc["samples"]
    assert "t" in s
    n = len(s["t"])
    assert n == 2001, n  # 0 .. 2 s every 1 ms, both ends included
    assert s["t"][0] == 0 and math.isclose(s["t"][-1], 2.0)
    for name in STATES + OUTPUTS:
        assert name in s, name
        assert len(s[name]) == n, name
        assert all(isinstance(v, float) and math.isfinite(v) for v in s[name]), name


def test_simulate_parameter_override_reaches_the_json(capsys, tmp_path: Path):
    out = tmp_path / "run.json"
    res = run_main(capsys, "simulate", DRIVELINE, "-p", "f=5", "-p", "Tp=200",
                   "--t-end", "0.2", "--json", str(out))
    assert res.rc == 0, show(res)
    params = json.loads(out.read_text(encoding="utf-8"))["parameters"]
    assert params["f"] == 5 and params["Tp"] == 200 and params["I1"] == 0.2


def test_simulate_json_to_stdout_is_json_only(capsys):
    res = run_main(capsys, "simulate", DRIVELINE, "--t-end", "0.5", "--json", "-")
    assert res.rc == 0, show(res)
    doc = json.loads(res.out)  # fails if anything else shares stdout
    assert doc["model"] == "driveline"
    assert "Traceback" not in res.err
    assert "driveline" in res.err  # the run summary goes to stderr


def test_simulate_json_to_stdout_in_subprocess():
    res = run_subprocess("simulate", DRIVELINE, "--t-end", "0.5", "--json", "-")
    assert res.rc == 0, show(res)
    assert json.loads(res.out)["model"] == "driveline"


def test_simulate_csv(capsys, tmp_path: Path):
    out = tmp_path / "run.csv"
    res = run_main(capsys, "simulate", DRIVELINE, "--t-end", "1", "--dt-out", "0.01",
                   "--csv", str(out))
    assert res.rc == 0, show(res)
    with out.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    # every column with its unit where the model declares one
    assert header[:2] == ["t [s]", "mode"]
    assert {"delta2 [rad]", "delta1_dot [rad/s]", "Tf [N m]", "energy [J]", "power_in [W]"} <= set(
        header), header
    assert {h.split(" [")[0] for h in header} >= set(STATES + OUTPUTS), header
    assert len(body) == 101, len(body)
    for row in body:
        assert len(row) == len(header)
        assert row[1] in MODES
        assert all(math.isfinite(float(v)) for i, v in enumerate(row) if i != 1)
    assert float(body[0][0]) == 0 and math.isclose(float(body[-1][0]), 1.0)


def test_simulate_json_and_csv_cannot_both_use_stdout(capsys):
    res = run_main(capsys, "simulate", DRIVELINE, "--t-end", "0.1", "--json", "-", "--csv", "-")
    assert_clean_refusal(res, "standard output")


def test_simulate_stopped_early_exits_3_and_still_writes(capsys, tmp_path: Path):
    out = tmp_path / "run.json"
    res = run_main(capsys, "simulate", DRIVELINE, "--t-end", "2", "--max-events", "3",
                   "--json", str(out))
    assert res.rc == 3, show(res)
    assert "Traceback" not in res.err
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert len(doc["transitions"]) == 3 and doc["status"] != "completed"


# ------------------------------------------------------------ bad parameters
@pytest.mark.parametrize("param, expects", [
    ("nosuch=1", ("unknown parameter 'nosuch'",)),
    ("I2=-1", ("I2", "> 0")),
    ("I1=0", ("I1", "> 0")),
    ("C=-1", ("C", "minimum")),
    ("f=nan", ("f",)),
    ("f=inf", ("f",)),
    ("f=1e999", ("f", "not finite")),
    ("f=1/0", ("f", "division by zero")),
    ("f=acos(2)", ("f", "not finite")),
    ("f=__import__('os').system('touch pwsys_injection_marker')", ("f",)),
    ("f=f", ("cycle",)),
    ("K=sqrt(-1)", ("K",)),
    ("K=log(0)", ("K",)),
], ids=lambda v: v if isinstance(v, str) else None)
def test_simulate_bad_parameter(capsys, tmp_path: Path, monkeypatch, param: str, expects):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "run.json"
    res = run_main(capsys, "simulate", DRIVELINE, "-p", param, "--t-end", "0.1",
                   "--json", str(out))
    assert_clean_refusal(res, *expects)
    assert len(res.err.strip().splitlines()) == 1, show(res)
    assert not out.exists(), "nothing may be written for a refused run"
    assert not (tmp_path / MARKER).exists()


def test_simulate_bad_parameter_in_subprocess():
    res = run_subprocess("simulate", DRIVELINE, "-p", "I2=-1", "--t-end", "0.1")
    assert_clean_refusal(res, "I2")


@pytest.mark.parametrize("args", [
    ["-p", "f"], ["-p", "f="], ["-p", "=3"],
    ["--t-end", "0"], ["--t-end", "-1"], ["--t-end", "nan"], ["--t-end", "inf"],
    ["--t-end", "abc"], ["--t-end", "1", "--dt-out", "0"], ["--t-end", "1", "--dt-out", "-1"],
    ["--t-end", "1", "--max-events", "0"], ["--t-end", "1", "--max-events", "x"], [],
], ids=lambda a: " ".join(a) or "no-t-end")
def test_simulate_bad_arguments(capsys, args):
    res = run_main(capsys, "simulate", DRIVELINE, *args)
    assert res.rc == 2, show(res)
    assert "Traceback" not in res.out + res.err and res.err.strip()


def test_no_command_exits_2(capsys):
    res = run_main(capsys)
    assert res.rc == 2 and "Traceback" not in res.err


def test_version(capsys):
    res = run_main(capsys, "--version")
    assert res.rc == 0 and "pwsys" in res.out


def test_simulate_unwritable_json_path(capsys, tmp_path: Path):
    res = run_main(capsys, "simulate", DRIVELINE, "--t-end", "0.1",
                   "--json", str(tmp_path / "no" / "such" / "dir" / "run.json"))
    assert_clean_refusal(res, "run.json")


def test_simulate_unwritable_csv_path(capsys, tmp_path: Path):
    res = run_main(capsys, "simulate", DRIVELINE, "--t-end", "0.1",
                   "--csv", str(tmp_path / "no" / "such" / "dir" / "run.csv"))
    assert_clean_refusal(res, "run.csv")


def test_simulate_t_end_before_initial_time(capsys, tmp_path: Path):
    model = tmp_path / "late.yaml"
    text = BLOCK.read_text(encoding="utf-8")
    assert "  time: 0\n" in text
    model.write_text(text.replace("  time: 0\n", "  time: 5\n"), encoding="utf-8")
    res = run_main(capsys, "simulate", str(model), "--t-end", "2")
    assert_clean_refusal(res, "t-end")


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))


def test_simulate_too_many_samples_is_refused(tmp_path: Path):
    start = time.monotonic()
    res = run_subprocess("simulate", DRIVELINE, "--t-end", "2", "--dt-out", "1e-10",
                         cwd=tmp_path, preexec=_limit_memory)
    assert time.monotonic() - start < 20
    assert_clean_refusal(res, "dt-out")


def test_output_files_have_normal_permissions(tmp_path):
    import os
    import stat

    from pwsys.outputs.export import atomic_open

    path = tmp_path / "out.json"
    with atomic_open(str(path)) as fh:
        fh.write("{}")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
