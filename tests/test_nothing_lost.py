"""Nothing lost, nothing corrupted, every error one line (the CLI at its edges).

Outputs never overwrite an input or each other; writes go through links and
into devices instead of replacing them; a checkpoint is locked, checked chunk by
chunk and survives torn lines and dead workers (what was computed is kept, the
rest is "not computed", exit 3); SIGTERM leaves no temporary file; bad inputs
(devices and FIFOs as models, duplicate overrides, huge sweeps, control
characters in model text) get one line, not a traceback or a hang.
"""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import MODELS, TESTS, run_cli

import pwsys
from pwsys.analysis.checkpoint import Checkpoint, sweep_header

DRIVELINE = MODELS / "driveline.yaml"




def one_line_refusal(rc: int, out: str, err: str, *expect: str) -> None:
    assert rc == 2, (rc, out, err)
    assert "Traceback" not in out + err
    for e in expect:
        assert e in err, err


@pytest.fixture
def model_copy(tmp_path: Path) -> Path:
    path = tmp_path / "M.yaml"
    path.write_text(DRIVELINE.read_text())
    return path


# --------------------------------------------------------------- outputs and inputs
@pytest.mark.parametrize("argv", [
    ["simulate", "{M}", "--t-end", "0.1", "--json", "{M}"],
    ["simulate", "{M}", "--t-end", "0.1", "--csv", "{link}"],
    ["steady", "{M}", "--json", "{M}"],
    ["sweep", "{M}", "--param", "f", "--range", "5", "6", "--num", "2", "--csv", "{M}"],
    ["sweep", "{M}", "--param", "f", "--range", "5", "6", "--num", "2",
     "--checkpoint", "{M}"],
    ["boundaries", "{M}", "--param", "f", "--range", "1", "40", "--json", "{M}"],
])
def test_an_output_that_is_the_model_is_refused(capsys, model_copy: Path, tmp_path: Path,
                                                argv: list[str]) -> None:
    link = tmp_path / "link.yaml"
    link.symlink_to(model_copy)
    before = model_copy.read_bytes()
    args = [a.format(M=model_copy, link=link) for a in argv]
    one_line_refusal(*run_cli(capsys, *args), "it is the input")
    assert model_copy.read_bytes() == before


def test_two_outputs_on_one_file_are_refused(capsys, tmp_path: Path) -> None:
    r = tmp_path / "r.json"
    one_line_refusal(*run_cli(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "5", "6",
                              "--num", "2", "--json", r, "--checkpoint", r), "same file")
    one_line_refusal(*run_cli(capsys, "simulate", DRIVELINE, "--t-end", "0.1", "--json", r,
                              "--csv", r), "same file")
    assert not r.exists()


def test_a_link_is_written_through_and_a_device_in_place(capsys, tmp_path: Path) -> None:
    target = tmp_path / "target.json"
    target.write_text("old")
    link = tmp_path / "out.json"
    link.symlink_to(target)
    rc, _, err = run_cli(capsys, "simulate", DRIVELINE, "--t-end", "0.05", "--json", link)
    assert rc == 0, err
    assert link.is_symlink() and json.loads(target.read_text())["status"] == "completed"
    rc, _, err = run_cli(capsys, "simulate", DRIVELINE, "--t-end", "0.05", "--json",
                         "/dev/null")
    assert rc == 0, err
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = tmp_path / "read.json"
    with got.open("wb") as sink:
        reader = subprocess.Popen(["cat", str(fifo)], stdout=sink)
        rc, _, err = run_cli(capsys, "simulate", DRIVELINE, "--t-end", "0.05", "--json", fifo)
        reader.wait(timeout=30)
    data = got.read_bytes()
    assert rc == 0, err
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert json.loads(data)["status"] == "completed"


# --------------------------------------------------------------------- checkpoints
def _header(values: list[float]) -> dict:
    return sweep_header("sha", "f", values, [{}], 8, 1e-10, 32)


def test_a_checkpoint_in_use_is_refused(tmp_path: Path) -> None:
    path = str(tmp_path / "c.jsonl")
    first = Checkpoint(path, _header([1.0]), resume=False)
    first.add(0, 0, [{"value": 1.0}])
    with pytest.raises(pwsys.PwsysError, match="in use by another running sweep"):
        Checkpoint(path, _header([1.0]), resume=False)
    with pytest.raises(pwsys.PwsysError, match="in use"):
        Checkpoint(path, _header([1.0]), resume=True)
    first.close()
    again = Checkpoint(path, _header([1.0]), resume=True)  # untouched by the refusals
    assert again.chunks == {(0, 0): [{"value": 1.0}]}
    again.close()


def test_a_torn_last_line_does_not_swallow_the_next_chunk(tmp_path: Path) -> None:
    path = tmp_path / "c.jsonl"
    ck = Checkpoint(str(path), _header([1.0, 2.0, 3.0]), resume=False)
    ck.add(0, 0, [{"value": 1.0}])
    ck.close()
    with path.open("a") as fh:
        fh.write('{"curve": 0, "chunk": 1, "points": [{"val')  # died mid-write
    ck = Checkpoint(str(path), _header([1.0, 2.0, 3.0]), resume=True)
    assert set(ck.chunks) == {(0, 0)}
    ck.add(0, 2, [{"value": 3.0}])
    ck.close()
    ck = Checkpoint(str(path), _header([1.0, 2.0, 3.0]), resume=True)
    assert set(ck.chunks) == {(0, 0), (0, 2)}
    ck.close()


def test_resume_recomputes_a_chunk_of_other_values(capsys, tmp_path: Path) -> None:
    """A chunk whose points are not at the header's values (another sweep wrote it) is
    computed again, not mixed in."""
    js, ck = tmp_path / "s.json", tmp_path / "s.ckpt"
    args = ["sweep", DRIVELINE, "--param", "f", "--range", "5", "8", "--num", "4", "--json",
            js, "--checkpoint", ck]
    rc, _, err = run_cli(capsys, *args)
    assert rc == 0, err
    want = json.loads(js.read_text())
    values = np.linspace(5, 8, 4).tolist()
    header = sweep_header(pwsys.load(DRIVELINE).fingerprint, "f", values, [{}], 8, 1e-10, 32,
                          None, 60.0, 200_000, 32)
    forged = [dict(p, value=p["value"] + 0.5) for p in want["curves"][0]["points"]]
    ck.write_text(json.dumps(header) + "\n" + json.dumps(
        {"curve": 0, "chunk": 0, "points": forged}) + "\n")
    rc, _, err = run_cli(capsys, *args, "--resume")
    assert rc == 0, err
    assert json.loads(js.read_text()) == want


_REAL_RUN_CHUNK = None


def dies_above_ten(model, values, *a, **k):
    """``run_chunk`` that kills its worker for every chunk starting above f = 10."""
    if values[0] > 10:
        os._exit(1)
    return _REAL_RUN_CHUNK(model, values, *a, **k)


@pytest.mark.subprocess
def test_workers_dying_twice_keep_what_was_computed(capsys, tmp_path: Path,
                                                    monkeypatch) -> None:
    import pwsys.analysis.sweep as sweep_mod

    global _REAL_RUN_CHUNK
    _REAL_RUN_CHUNK = sweep_mod.run_chunk
    js, ck = tmp_path / "s.json", tmp_path / "s.ckpt"
    args = ["sweep", DRIVELINE, "--param", "f", "--range", "4", "20", "--num", "70",
            "--workers", "2", "--json", js, "--checkpoint", ck]
    monkeypatch.setattr(sweep_mod, "run_chunk", dies_above_ten)
    rc, out, err = run_cli(capsys, *args)
    assert rc == 3, (out, err)
    assert "38 not computed" in out and "--resume" in err
    pts = json.loads(js.read_text())["curves"][0]["points"]
    assert sum(p["method"] == "not computed" for p in pts) == 38
    assert all(p["converged"] for p in pts[:32])
    assert ck.exists()
    monkeypatch.setattr(sweep_mod, "run_chunk", _REAL_RUN_CHUNK)
    rc, out, err = run_cli(capsys, *args, "--resume")
    assert rc == 0, err
    pts = json.loads(js.read_text())["curves"][0]["points"]
    assert len(pts) == 70 and all(p["converged"] for p in pts) and not ck.exists()


def test_a_sweep_where_every_point_failed_exits_3(capsys) -> None:
    rc, out, err = run_cli(capsys, "sweep", DRIVELINE, "--param", "K", "--range", "-10",
                           "-5", "--num", "3")
    assert rc == 3, (out, err)
    assert "every point failed" in err and "Traceback" not in err


# ------------------------------------------------------------- signals and processes
@pytest.mark.subprocess
def test_sigterm_leaves_no_temporary_file(tmp_path: Path) -> None:
    out = tmp_path / "big.json"
    p = subprocess.Popen([sys.executable, "-P", "-m", "pwsys", "simulate", str(DRIVELINE),
                          "--t-end", "10", "--dt-out", "0.00001", "--json", str(out)],
                         cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".pwsys-*.tmp")) and time.monotonic() < deadline:
        if p.poll() is not None:
            pytest.fail(f"finished before SIGTERM: {p.stderr.read()}")
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    p.wait(timeout=60)
    assert p.returncode == 128 + signal.SIGTERM
    assert not list(tmp_path.glob(".pwsys-*")) and not out.exists()


def _children(pid: int) -> list[int]:
    found = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in found.split()]


@pytest.mark.subprocess
def test_killing_a_parallel_sweep_leaves_no_workers(tmp_path: Path) -> None:
    p = subprocess.Popen([sys.executable, "-P", "-m", "pwsys", "sweep", str(DRIVELINE),
                          "--param", "f", "--range", "1", "40", "--num", "3000", "--workers",
                          "2", "--json", str(tmp_path / "s.json")], cwd=tmp_path,
                         stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while len(_children(p.pid)) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)  # the pool's workers have started their chunks
    workers = _children(p.pid)
    assert len(workers) >= 2
    p.kill()
    p.wait()

    def alive() -> list[int]:
        return [w for w in workers if Path(f"/proc/{w}").exists()
                and "Z" not in Path(f"/proc/{w}/stat").read_text().split()[2]]

    deadline = time.monotonic() + 10
    while alive() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(), alive()


# ------------------------------------------------------------------ one-line errors
@pytest.mark.parametrize("path", ["/dev/zero", "/dev/urandom"])
def test_a_device_as_the_model_is_refused(capsys, path: str) -> None:
    one_line_refusal(*run_cli(capsys, "check", path), "not a regular file")


def test_a_fifo_as_the_model_is_refused_without_blocking(capsys, tmp_path: Path) -> None:
    fifo = tmp_path / "model.yaml"
    os.mkfifo(fifo)
    t = time.monotonic()
    one_line_refusal(*run_cli(capsys, "check", fifo), "not a regular file")
    assert time.monotonic() - t < 5


def test_a_parameter_given_twice_is_refused(capsys) -> None:
    one_line_refusal(*run_cli(capsys, "simulate", DRIVELINE, "--t-end", "0.1", "-p", "f=5",
                              "-p", "f=6"), "given twice")


def test_a_huge_sweep_is_refused_before_it_starts(capsys) -> None:
    t = time.monotonic()
    one_line_refusal(*run_cli(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "1",
                              "40", "--num", "1000000000"), "limit")
    assert time.monotonic() - t < 5


def test_a_descending_sweep_runs(capsys, tmp_path: Path) -> None:
    js = tmp_path / "d.json"
    rc, _, err = run_cli(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "10", "1",
                         "--num", "4", "--json", js)
    assert rc == 0, err
    pts = json.loads(js.read_text())["curves"][0]["points"]
    assert [p["value"] for p in pts] == [10.0, 7.0, 4.0, 1.0]


def test_control_characters_in_model_text_are_escaped(capsys, tmp_path: Path) -> None:
    text = (TESTS / "models" / "coulomb_oscillator.yaml").read_text().replace(
        "description: 1-dof oscillator with a Coulomb contact that can stick.",
        'description: "\\e[2J\\e]0;pwned\\a 1-dof oscillator"', 1)
    model = tmp_path / "esc.yaml"
    model.write_text(text)
    rc, out, err = run_cli(capsys, "check", model)
    assert rc == 0, err
    assert "\x1b" not in out + err and "\x07" not in out + err
    assert "\\x1b[2J" in out


def test_a_diverging_run_keeps_its_samples() -> None:
    text = (TESTS / "models" / "coulomb_oscillator.yaml").read_text().replace(
        "k:  {value: 100, unit: N/m, positive: true}", "k:  {value: 100, unit: N/m}")
    model = pwsys.loads(text, "unstable.yaml")
    run = pwsys.simulate(model, 100.0, params={"k": -100.0}, dt_out=0.1)
    assert run.status == "diverged"
    assert run.t[-1] >= run.final_time - 0.1 and len(run.t) > 100
    # finite until the flow overflows (e^{10 t} reaches 1e308 near t = 71)
    assert np.all(np.isfinite(run.x[run.t < 70.0])) and np.sum(run.t < 70.0) == 700


OSCILLATOR_TEXT = (TESTS / "models" / "coulomb_oscillator.yaml").read_text()


def _with_output(tmp_path: Path, name: str, lines: str) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(OSCILLATOR_TEXT.replace(
        "definitions:                          # shorthand, substituted where used\n"
        "  spring: k*x + c*v", "definitions:\n  spring: k*x + c*v\n" + lines[0]).replace(
        "  power_lost: c*v**2 + Ff*v", "  power_lost: c*v**2 + Ff*v\n" + lines[1]))
    return path


def test_check_time_does_not_grow_with_a_chain_of_squares(capsys, tmp_path: Path) -> None:
    """20 definitions, each the square of the one before: (x + 1)^(2^19) (its expansion
    has half a million terms; it took minutes at 16)."""
    defs = "\n".join(f"  d{i}: d{i - 1}*d{i - 1}" if i else "  d0: x + 1" for i in range(20))
    model = _with_output(tmp_path, "chain", (defs, "  chain: d19"))
    t = time.monotonic()
    rc, out, err = run_cli(capsys, "check", model)
    assert rc == 0, err
    assert time.monotonic() - t < 10


def test_a_long_flat_sum_is_not_called_deeply_nested(capsys, tmp_path: Path) -> None:
    total = " + ".join(f"{'x' if i % 2 else 'v'}*{i}" for i in range(200))
    model = _with_output(tmp_path, "flat", ("", f"  flat: {total}"))
    rc, out, err = run_cli(capsys, "check", model)
    assert rc == 0, err
    run = pwsys.simulate(pwsys.load(model), 0.5, dt_out=0.1)
    x, v = run["x"], run["v"]
    want = sum((x if i % 2 else v) * i for i in range(200))
    assert np.allclose(run["flat"], want, rtol=1e-12, atol=1e-12)


def test_deeply_nested_yaml_is_one_line(capsys, tmp_path: Path) -> None:
    path = tmp_path / "deep.yaml"
    path.write_text("model: deep\nstates: " + "[" * 2000 + "]" * 2000 + "\n")
    one_line_refusal(*run_cli(capsys, "check", path), "nesting")


def test_an_error_message_stays_one_short_line(capsys, tmp_path: Path) -> None:
    name = "q" * 300_000
    path = tmp_path / "long.yaml"
    path.write_text(OSCILLATOR_TEXT.replace("  power_lost: c*v**2 + Ff*v",
                                            f"  power_lost: c*v**2 + {name}"))
    rc, out, err = run_cli(capsys, "check", path)
    one_line_refusal(rc, out, err)
    assert len(err) < 2000 and err.count("\n") == 1


def test_a_plot_that_cannot_be_drawn_is_refused_first(capsys, tmp_path: Path) -> None:
    t = time.monotonic()
    one_line_refusal(*run_cli(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "1",
                              "40", "--num", "400", "--plot", tmp_path / "out.txt"),
                     "plots are png")
    assert time.monotonic() - t < 5


def test_a_growing_response_is_no_steady_state(capsys, tmp_path: Path) -> None:
    path = tmp_path / "negk.yaml"
    path.write_text(OSCILLATOR_TEXT.replace("k:  {value: 100, unit: N/m, positive: true}",
                                            "k:  {value: 100, unit: N/m}"))
    rc, out, err = run_cli(capsys, "steady", path, "-p", "k=-100")
    assert rc == 3 and "grows without bound" in out and "Traceback" not in out + err


def test_a_full_disk_is_one_line(capsys) -> None:
    rc, out, err = run_cli(capsys, "simulate", DRIVELINE, "--t-end", "0.05", "--json",
                           "/dev/full")
    assert rc == 2 and "No space left" in err and "Traceback" not in err
    assert err.count("\n") == 1


def test_steady_without_harmonic_input_is_a_usage_error(capsys, tmp_path: Path) -> None:
    path = tmp_path / "free.yaml"
    path.write_text(OSCILLATOR_TEXT.replace("P: {value: P0*cos(w*t), unit: N}",
                                            "P: {value: P0, unit: N}"))
    one_line_refusal(*run_cli(capsys, "steady", path), "no harmonic input")


def test_a_guard_identically_zero_is_warned_about(capsys, tmp_path: Path) -> None:
    path = tmp_path / "idle.yaml"
    path.write_text(OSCILLATOR_TEXT.replace(
        "guard: P - spring - F         # fires when this crosses zero ...",
        "guard: c*v + c*x").replace("c:  {value: 0.2, unit: N s/m, min: 0}",
                                    "c:  {value: 0, unit: N s/m, min: 0}"))
    rc, out, err = run_cli(capsys, "check", path)
    assert rc == 0 and "warning: guard 'c*v + c*x' of mode stick is identically zero" in err
