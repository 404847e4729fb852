"""``--engine`` on ``pwsys steady``/``sweep`` and the benchmark suite (``pwsys bench --quick``).

Contract: ``--engine numpy`` runs the numpy path and says so (``engine: numpy``
in the summary, ``"engine"`` in the JSON); a bad engine name is refused with
exit 2 and one line; ``pwsys bench --quick`` runs the benchmark in under a
minute, writes JSON with every work item, and its accuracy check (the
hand-written solve_ivp approach against pwsys's exact d2 max) passes.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pwsys.cli import main

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # ``validation`` is not an installed package
    sys.path.insert(0, str(ROOT))

from validation.benchmarks import accuracy, plain  # noqa: E402

DRIVELINE = str(ROOT / "models" / "driveline.yaml")


def run(capsys, *args: str) -> tuple[int, str, str]:
    rc = main(list(args))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_steady_engine_numpy(capsys) -> None:
    rc, out, err = run(capsys, "steady", DRIVELINE, "-p", "f=7", "--engine", "numpy")
    assert rc == 0, err
    assert "  engine: numpy" in out.splitlines()
    rc, out, err = run(capsys, "steady", DRIVELINE, "-p", "f=7", "--engine", "numpy",
                       "--json", "-")
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["engine"] == "numpy" and doc["converged"]
    assert "engine: numpy" in err  # the summary moves to stderr with --json -


def test_sweep_engine_numpy(capsys, tmp_path: Path) -> None:
    js = tmp_path / "s.json"
    rc, out, err = run(capsys, "sweep", DRIVELINE, "--param", "f", "--range", "5", "9",
                       "--num", "3", "--engine", "numpy", "--json", str(js))
    assert rc == 0, err
    assert "  engine: numpy" in out.splitlines()
    pts = json.loads(js.read_text())["curves"][0]["points"]
    assert len(pts) == 3 and all(p["engine"] == "numpy" and p["converged"] for p in pts)


@pytest.mark.parametrize("command", [["steady", DRIVELINE],
                                     ["sweep", DRIVELINE, "--param", "f", "--range", "1", "2"]])
def test_bad_engine_is_one_line(capsys, command: list[str]) -> None:
    rc, out, err = run(capsys, *command, "--engine", "numbaa")
    assert rc == 2 and out == ""
    assert err.strip().count("\n") == 0 and "--engine must be one of" in err, err


def test_compiled_engine_reports_what_ran(capsys) -> None:
    """Until the kernel lands, a clear failure (exit 3); afterwards it says 'compiled'."""
    rc, out, err = run(capsys, "steady", DRIVELINE, "--engine", "compiled")
    if rc == 0:
        assert "  engine: compiled" in out.splitlines()
    else:
        assert rc == 3 and "compiled" in err and "Traceback" not in err


def test_plain_approach_matches_pwsys_at_7hz() -> None:
    """The hand-written solve_ivp model agrees with pwsys within its own tolerance."""
    import pwsys
    from pwsys.analysis.periodic import steady_state

    orbit = steady_state(pwsys.load(DRIVELINE).instantiate({"f": 7.0}), engine="numpy")
    exact = orbit.outputs["delta2"].max
    res = plain.steady_state(plain.Driveline(f=7.0))
    assert res.converged and res.transitions == orbit.transitions_per_period == 6
    rho = max(abs(m) for m in orbit.floquet_multipliers)
    tol = accuracy.plain_tolerance(exact, float(np.linalg.norm(res.x0[plain.ACTIVE])), rho)
    assert 1e-7 < tol < 1e-4  # a real bound, neither zero nor vacuous
    assert abs(res.d2_max - exact) <= tol
    # the two differ by the period-repeat truncation, not by a wrong model
    assert abs(res.d2_max - exact) > 1e-12


def test_bench_quick(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-m", "pwsys", "bench", "--quick", "--json", str(out)],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    # Not a timed test (benchmarks print their times; a loaded CI machine must not fail it).
    assert p.returncode == 0, p.stderr[-3000:]
    doc = json.loads(out.read_text())
    for key in ("machine", "settings", "single", "sweep", "scaling", "accuracy", "passed",
                "wall_time"):
        assert key in doc
    assert doc["passed"] is True and doc["settings"]["quick"] is True
    assert doc["machine"]["cores"] >= 1 and doc["machine"]["numpy"]
    rows = {r["key"]: r for r in doc["single"]["rows"]}
    assert set(rows) >= {"plain", "smooth_lsoda", "smooth_rk45", "pwsys_numpy",
                         "pwsys_compiled"}
    assert rows["pwsys_numpy"]["timing"]["n"] >= 2 and rows["pwsys_numpy"]["engine"] == "numpy"
    assert rows["pwsys_compiled"]["available"] and rows["pwsys_compiled"]["engine"] == "compiled"
    # accuracy: recompute the plain check from the numbers in the JSON
    exact = doc["single"]["exact_d2_max"]
    assert exact == pytest.approx(0.4583987, abs=1e-6)  # Duan & Singh driveline, 7 Hz
    checks = doc["accuracy"]["checks"]
    plain_checks = [c for c in checks if c["what"] == "plain vs pwsys"]
    assert len(plain_checks) == 1 + len(doc["sweep"]["subset"])
    for c in plain_checks:
        assert c["ok"] and c["abs_err"] <= c["tol"] and math.isfinite(c["tol"])
    assert abs(rows["plain"]["d2_max"] - exact) <= plain_checks[0]["tol"]
    assert abs(rows["pwsys_compiled"]["d2_max"] - exact) <= 1e-9 * abs(exact)
    # the smoothed model is a different model: its d2 max is off by far more
    assert abs(rows["smooth_lsoda"]["d2_max"] - exact) > 10 * abs(rows["plain"]["d2_max"]
                                                                  - exact)
    assert "PASS" in p.stdout and "| approach" in p.stdout
    assert "[bench]" in p.stderr and "[bench]" not in p.stdout
