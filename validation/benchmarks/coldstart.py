"""Start-up cost of the kernel: the first ``pwsys.steady_state`` call in a fresh process.

Measured in fresh interpreters (``python -m validation.benchmarks.coldstart``
is the child): *cold* with an empty temporary ``NUMBA_CACHE_DIR`` (every
kernel entry point a steady state needs is compiled), *warm start* with the
default cache (the caller's ``NUMBA_CACHE_DIR``, or numba's own) after one run
has filled it (loaded from the cache). The child prints one JSON line: the
import time of pwsys, the first and the second call (7 Hz), and whether the
call succeeded at all.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
CHILD_TIMEOUT = 300.0


def _child() -> dict[str, Any]:
    t = time.perf_counter()
    import pwsys

    t_import = time.perf_counter() - t
    model = pwsys.load(ROOT / "models" / "driveline.yaml")
    out: dict[str, Any] = {"import": t_import, "available": True, "message": ""}
    try:
        t = time.perf_counter()
        orbit = pwsys.steady_state(model, params={"f": 7.0})
        out["first_call"] = time.perf_counter() - t
        t = time.perf_counter()
        pwsys.steady_state(model, params={"f": 7.0})
        out["second_call"] = time.perf_counter() - t
        out["note"] = "converged" if orbit.converged else "not converged"
    except pwsys.PwsysError as exc:
        out.update(available=False, message=str(exc))
    return out


def measure(cache_dir: str | None) -> dict[str, Any]:
    """Run the child once; ``cache_dir`` None means numba's default cache."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    proc = subprocess.run([sys.executable, "-m", "validation.benchmarks.coldstart"],
                          cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=CHILD_TIMEOUT, check=False)
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return {"available": False, "message": f"child failed: {tail}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def cold_and_warm() -> dict[str, dict[str, Any]]:
    """Cold (fresh temporary cache) and warm-start (default cache, second run) figures."""
    with tempfile.TemporaryDirectory(prefix="pwsys-numba-") as tmp:
        cold = measure(tmp)
    if not cold.get("available"):
        return {"cold": cold, "warm": dict(cold)}
    measure(None)  # fills the default cache if it is empty
    return {"cold": cold, "warm": measure(None)}


if __name__ == "__main__":
    print(json.dumps(_child()))
