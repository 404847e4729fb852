"""The analysis commands end to end: steady, sweep, boundaries (JSON, CSV, plots, --vary,
--workers, --scheduler on a real Dask LocalCluster)."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pwsys.cli import main

ROOT = Path(__file__).resolve().parents[1]
DRIVELINE = str(ROOT / "models" / "driveline.yaml")


def run(capsys, *args: str) -> tuple[int, str, str]:
    rc = main(list(args))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_steady_json_to_stdout(capsys) -> None:
    rc, out, err = run(capsys, "steady", DRIVELINE, "-p", "f=10", "-p", "Tsf=250",
                       "--json", "-")
    assert rc == 0
    doc = json.loads(out)
    for key in ("period", "periods", "converged", "floquet_multipliers",
                "transitions_per_period", "mode_fraction", "outputs"):
        assert key in doc
    assert doc["converged"] and doc["periods"] == 1
    assert doc["period"] == pytest.approx(0.1)
    assert doc["transitions_per_period"] == 4  # two slips per cycle (Fig 15a)
    assert set(doc["outputs"]["delta2"]) == {"max", "min", "mean", "rms"}
    assert "period-1 orbit" in err


def test_steady_not_periodic_exits_3(capsys, tmp_path: Path) -> None:
    # The clearance oscillator at omega = 0.92 has no stable period-1 orbit: the motion
    # from rest does not settle within 400 periods, and Newton from 32 other starts finds
    # only an unstable one.
    out = tmp_path / "o.json"
    rc, stdout, _ = run(capsys, "steady", str(Path(DRIVELINE).parent / "clearance.yaml"),
                        "-p", "omega=0.92", "--n-max", "1", "--json", str(out))
    assert rc == 3
    doc = json.loads(out.read_text())
    assert doc["converged"] is False and doc["other_start"] is False
    assert "no attracting periodic orbit" in doc["message"]
    assert "32 other starts" in doc["message"] and "unstable period-1 orbit" in doc["message"]
    assert "not periodic" in stdout


def test_sweep_outputs(capsys, tmp_path: Path) -> None:
    js, cs, png = tmp_path / "s.json", tmp_path / "s.csv", tmp_path / "s.png"
    rc, out, err = run(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "2", "30",
                       "--num", "8", "--outputs", "delta2", "Tf", "--json", str(js),
                       "--csv", str(cs), "--plot", str(png))
    assert rc == 0, err
    doc = json.loads(js.read_text())
    assert doc["parameter"] == "f" and len(doc["curves"]) == 1
    pts = doc["curves"][0]["points"]
    assert len(pts) == 8 and all(p["converged"] for p in pts)
    assert doc["boundaries"][0]["intervals"]
    assert doc["units"]["f"] == "Hz" and doc["units"]["Tf"] == "N m"
    assert doc["curves"][0]["units"]["delta2"] == "rad"
    rows = list(csv.reader(cs.open()))  # the units in the header
    assert rows[0][:2] == ["f [Hz]", "converged"] and "delta2_max [rad]" in rows[0]
    assert "Tf_rms [N m]" in rows[0]
    assert len(rows) == 9
    assert png.stat().st_size > 10_000
    assert "8/8" in err


def test_sweep_vary_family_with_workers(capsys, tmp_path: Path) -> None:
    js = tmp_path / "v.json"
    rc, _, err = run(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "4", "20",
                     "--num", "6", "--vary", "I2=0.002,0.02,0.04", "--workers", "2",
                     "--json", str(js), "--plot", str(tmp_path / "v.png"))
    assert rc == 0, err
    doc = json.loads(js.read_text())
    assert doc["vary"] == "I2" and [c["fixed"]["I2"] for c in doc["curves"]] == [
        0.002, 0.02, 0.04]  # numbers, not strings
    assert len(doc["boundaries"]) == 3


def test_sweep_on_dask_scheduler(capsys, tmp_path: Path, dask_cluster) -> None:
    js = tmp_path / "d.json"
    rc, _, err = run(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "5", "15",
                     "--num", "6", "--scheduler", dask_cluster.scheduler_address,
                     "--json", str(js))
    assert rc == 0, err
    pts = json.loads(js.read_text())["curves"][0]["points"]
    assert [p["value"] for p in pts] == pytest.approx([5, 7, 9, 11, 13, 15])


def test_sweep_bad_arguments(capsys) -> None:
    rc, _, err = run(capsys, "sweep", DRIVELINE, "--param", "g", "--range", "1", "2")
    assert rc == 2 and "unknown parameter 'g'" in err
    rc, _, err = run(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "1", "2",
                     "--outputs", "nosuch")
    assert rc == 2 and "unknown output" in err
    rc, _, err = run(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "1", "2",
                     "--scheduler", "tcp://127.0.0.1:1")
    assert rc == 2 and "Dask scheduler" in err


def test_boundaries_json_and_vary(capsys, tmp_path: Path) -> None:
    rc, out, _ = run(capsys, "boundaries", DRIVELINE, "--param", "f", "--range", "0.5", "40",
                     "--json", "-")
    assert rc == 0
    doc = json.loads(out)
    assert len(doc["intervals"]) == 1
    lo, hi = doc["intervals"][0]
    assert 1.5 < lo < 2.5 and 13 < hi < 16
    png = tmp_path / "b.png"
    rc, out, _ = run(capsys, "boundaries", DRIVELINE, "--param", "f", "--range", "0.5", "40",
                     "--vary", "Tsf=250,350,450,550", "--json", "-", "--plot", str(png))
    doc = json.loads(out)
    assert rc == 0 and len(doc["curves"]) == 4 and png.exists()
    rc, _, err = run(capsys, "boundaries", DRIVELINE, "--param", "f", "--range", "1", "40",
                     "--mode", "nosuch")
    assert rc == 2 and "unknown mode" in err


def test_python_m_pwsys_steady() -> None:
    res = subprocess.run([sys.executable, "-P", "-m", "pwsys", "steady", DRIVELINE, "-p",
                          "f=25", "--json", "-"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["transitions_per_period"] == 0


def test_sweep_json_is_byte_identical_for_any_number_of_workers(capsys, tmp_path: Path) -> None:
    paths = []
    for workers in ("1", "2"):
        js = tmp_path / f"w{workers}.json"
        rc, _, err = run(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "3", "25",
                         "--num", "20", "--workers", workers, "--json", str(js))
        assert rc == 0, err
        paths.append(js)
    assert paths[0].read_bytes() == paths[1].read_bytes()
    assert not list(tmp_path.glob("*.partial.jsonl"))  # removed once the results are written


def test_sweep_resume_after_interrupt(capsys, tmp_path: Path, monkeypatch) -> None:
    import pwsys.analysis.sweep as sweep_mod

    full = tmp_path / "full.json"  # 40 values: two chunks (the checkpoint's unit)
    rc, _, _ = run(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "3", "25",
                   "--num", "40", "--json", str(full))
    assert rc == 0
    real = sweep_mod.run_chunk
    calls = {"n": 0}

    def flaky(*a, **k):
        calls["n"] += 1
        if calls["n"] == 2:  # Ctrl-C during the second chunk
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(sweep_mod, "run_chunk", flaky)
    part = tmp_path / "part.json"
    rc, _, err = run(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "3", "25",
                     "--num", "40", "--json", str(part))
    assert rc == 130 and "--resume" in err and not part.exists()
    ckpt = tmp_path / "part.json.partial.jsonl"
    assert ckpt.exists() and len(ckpt.read_text().splitlines()) == 2  # header + 1 chunk
    monkeypatch.setattr(sweep_mod, "run_chunk", real)
    calls["n"] = 0
    rc, _, err = run(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "3", "25",
                     "--num", "40", "--json", str(part), "--resume")
    assert rc == 0, err
    assert part.read_bytes() == full.read_bytes()
    assert not ckpt.exists()
    # A checkpoint of another sweep is refused.
    rc, _, _ = run(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "3", "25",
                   "--num", "40", "--json", str(part))
    bad = tmp_path / "other.jsonl"
    bad.write_text('{"pwsys_sweep_checkpoint": 1, "parameter": "Tsf"}\n')
    rc, _, err = run(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "3", "25",
                     "--num", "40", "--checkpoint", str(bad), "--resume")
    assert rc == 2 and "another sweep" in err


def test_failed_point_is_recorded_and_the_sweep_goes_on(capsys, tmp_path: Path) -> None:
    # I2 must be positive: the values -0.01 and 0 are unusable, the others are swept.
    js = tmp_path / "f.json"
    rc, _, err = run(capsys, "sweep", DRIVELINE, "--param", "I2", "--range", "-0.01", "0.03",
                     "--num", "5", "--json", str(js))
    assert rc == 0, err
    assert "I2=-0.01 failed:" in err and "I2=0 failed:" in err
    pts = json.loads(js.read_text())["curves"][0]["points"]
    assert [p["method"] for p in pts] == ["error", "error", "shooting", "shooting",
                                          "shooting"]
    assert all(p["converged"] for p in pts[2:])
    assert "I2 = -0.01 must be > 0" in pts[0]["message"]


def test_resume_refuses_a_checkpoint_of_another_engine(capsys, tmp_path: Path,
                                                        monkeypatch) -> None:
    """A checkpoint written by another engine (or pwsys version) is not mixed in."""
    import pwsys.analysis.sweep as sweep_mod

    real = sweep_mod.run_chunk
    calls = {"n": 0}

    def interrupted(*a, **k):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(sweep_mod, "run_chunk", interrupted)
    part = tmp_path / "part.json"
    args = ["sweep", DRIVELINE, "--param", "f", "--range", "3", "25", "--num", "40",
            "--json", str(part)]
    rc, _, _ = run(capsys, *args)
    assert rc == 130
    ckpt = tmp_path / "part.json.partial.jsonl"
    lines = ckpt.read_text().splitlines()
    header = json.loads(lines[0])
    assert header["engine"] and header["pwsys"] and header["model_sha256"]
    header["engine"] = "numpy"
    ckpt.write_text("\n".join([json.dumps(header)] + lines[1:]) + "\n")
    monkeypatch.setattr(sweep_mod, "run_chunk", real)
    rc, _, err = run(capsys, *args, "--resume")
    assert rc == 2 and "another engine" in err and "numpy" in err, err
    assert not part.exists()


_REAL_RUN_CHUNK = None
_DIED_MARKER: Path | None = None


def dies_once(*a, **k):
    """``run_chunk`` whose first call kills its worker process (module level: the pool
    pickles it by name, and forked workers see this module's globals)."""
    if not _DIED_MARKER.exists():
        _DIED_MARKER.write_text("x")
        os._exit(1)
    return _REAL_RUN_CHUNK(*a, **k)


def test_killed_worker_is_survived(capsys, tmp_path: Path, monkeypatch) -> None:
    """A worker process that dies mid-chunk: the pool is restarted and the sweep completes."""
    import pwsys.analysis.sweep as sweep_mod

    global _REAL_RUN_CHUNK, _DIED_MARKER
    _REAL_RUN_CHUNK, _DIED_MARKER = sweep_mod.run_chunk, tmp_path / "died-once"
    monkeypatch.setattr(sweep_mod, "run_chunk", dies_once)
    js = tmp_path / "k.json"
    rc, _, err = run(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "4", "20",
                     "--num", "10", "--workers", "2", "--json", str(js))
    assert rc == 0, err
    assert _DIED_MARKER.exists()
    pts = json.loads(js.read_text())["curves"][0]["points"]
    assert len(pts) == 10 and all(p["converged"] for p in pts)


def test_simulate_json_is_byte_identical_between_runs(capsys, tmp_path: Path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for path in (a, b):
        rc, _, _ = run(capsys, "simulate", DRIVELINE, "-p", "f=7", "--t-end", "2",
                       "--dt-out", "0.001", "--json", str(path))
        assert rc == 0
    assert a.read_bytes() == b.read_bytes()


def test_rerun_flags_on_every_command(capsys, tmp_path: Path) -> None:
    from pwsys.outputs.rerun_sink import verify_rrd

    files = {k: tmp_path / f"{k}.rrd" for k in ("simulate", "steady", "sweep")}
    assert main(["simulate", DRIVELINE, "--t-end", "1", "--rerun", str(files["simulate"])]) == 0
    assert main(["steady", DRIVELINE, "-p", "f=7", "--rerun", str(files["steady"])]) == 0
    assert main(["sweep", DRIVELINE, "--param", "f", "--range", "4", "10", "--num", "3",
                 "--rerun", str(files["sweep"])]) == 0
    for path in files.values():
        ok, text = verify_rrd(path)
        assert ok, text
    err = capsys.readouterr().err
    assert err.count("recording written to") == 3


def test_replay_without_display_says_so(capsys, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rec = tmp_path / "r.rrd"
    assert main(["simulate", DRIVELINE, "--t-end", "0.5", "--rerun", str(rec)]) == 0
    rc = main(["replay", str(rec)])
    err = capsys.readouterr().err
    assert rc == 2 and "no display" in err and "Traceback" not in err
    rc = main(["simulate", DRIVELINE, "--t-end", "0.5", "--spawn"])
    assert rc == 2 and "no display" in capsys.readouterr().err


def test_continue_outputs(capsys, tmp_path: Path) -> None:
    impact = str(ROOT / "models" / "impact.yaml")
    js, cs, png = tmp_path / "c.json", tmp_path / "c.csv", tmp_path / "c.png"
    rrd = tmp_path / "c.rrd"
    rc, out, err = run(capsys, "continue", impact, "--param", "omega", "--range", "0.4",
                       "1.0", "--outputs", "x", "v", "--json", str(js), "--csv", str(cs),
                       "--plot", str(png), "--rerun", str(rrd))
    assert rc == 0, err
    doc = json.loads(js.read_text())
    assert {"model", "parameter", "fixed", "branches", "special_points"} <= set(doc)
    point = doc["branches"][0]["points"][0]
    for key in ("value", "period", "t0", "x0", "mode0", "stable", "floquet_multipliers",
                "transitions_per_period", "sequence", "outputs"):
        assert key in point
    (grazing,) = doc["special_points"]
    assert grazing["type"] == "grazing" and "x - d" in grazing["detail"]
    assert "grazing at omega = 0.7106873" in out
    rows = list(csv.reader(cs.open()))
    assert rows[0][:2] == ["branch", "omega [rad/s]"] and "x_max [m]" in rows[0]
    assert len(rows) == len(doc["branches"][0]["points"]) + 1
    assert png.stat().st_size > 10_000
    assert rrd.stat().st_size > 10_000
    rc, _, err = run(capsys, "continue", impact, "--param", "omega", "--range", "0.4", "1.0",
                     "--outputs", "nope")
    assert rc == 2 and "unknown output 'nope'" in err


def test_regimes_outputs(capsys, tmp_path: Path) -> None:
    js, png, cs = tmp_path / "r.json", tmp_path / "r.png", tmp_path / "r.csv"
    rc, out, err = run(capsys, "regimes", DRIVELINE, "--param", "f", "--range", "1", "16",
                       "--num", "6", "--param2", "Tsf", "--range2", "300", "400", "--num2",
                       "3", "--json", str(js), "--plot", str(png), "--csv", str(cs))
    assert rc == 0, err
    doc = json.loads(js.read_text())
    rows = list(csv.reader(cs.open()))
    assert rows[0][:3] == ["f [Hz]", "Tsf [N m]", "regime"] and len(rows) == 19
    assert len(doc["grid"]) == 3 and len(doc["grid"][0]) == 6
    labels = {r["label"] for r in doc["regimes"]}
    assert "stick only" in labels
    # f = 16 Hz is pure stick by linear theory at every Tsf here (Fig 5): the last column.
    stick = next(r["id"] for r in doc["regimes"] if r["label"] == "stick only")
    assert all(row[-1] == stick for row in doc["grid"])
    assert png.stat().st_size > 10_000 and "regimes" in out


def test_continue_starts_from_a_steady_state_json(capsys, tmp_path: Path) -> None:
    impact = str(ROOT / "models" / "impact.yaml")
    orbit = tmp_path / "o.json"
    rc, _, err = run(capsys, "steady", impact, "-p", "omega=1.0", "--json", str(orbit))
    assert rc == 0, err
    js = tmp_path / "c.json"
    rc, out, err = run(capsys, "continue", impact, "--param", "omega", "--range", "0.95",
                       "1.05", "--start", str(orbit), "--json", str(js))
    assert rc == 0, err
    values = [p["value"] for p in json.loads(js.read_text())["branches"][0]["points"]]
    assert min(values) == pytest.approx(0.95) and max(values) == pytest.approx(1.05)
    assert 1.0 in values  # the start, both ways from it
    rc, _, err = run(capsys, "continue", impact, "--param", "omega", "--range", "0.95",
                     "1.05", "--start", str(tmp_path / "missing.json"))
    assert rc == 2 and "--start" in err and "Traceback" not in err
