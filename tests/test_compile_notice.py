"""The compile notice and the warm-up.

pwsys logs one warning on the ``pwsys`` logger when numba starts compiling one
of its functions in a process ("pwsys: compiling the numba kernel ...") and
nothing when the machine code comes from numba's disk cache:

* on a warm cache (this session's warm-up), simulations, steady states, sweeps
  and boundaries of models of every shape (harmonic or no input, conditions,
  resets, quadratic and general outputs, a non-linear mode) log no notice --
  in this process (``caplog``) and in a fresh process on the same cache (where
  numba's own compile events are counted too: none);
* in a fresh process with an empty ``NUMBA_CACHE_DIR``, compiling the kernel
  for a first simulation logs the notice exactly once while several pwsys
  functions are compiled (counted by numba's event API; the process is left
  once a few have compiled, so the test does not wait for the whole kernel).
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from helpers import SESSION, load_model
from test_options import FAST_RELAY
from test_steady_state import ALTERNATOR
from test_zeno import BALL

import pwsys

NOTICE = "compiling the numba kernel"


def workload() -> None:
    """A bit of everything a user runs, on models of different shapes."""
    for name in ("driveline", "bilinear", "clearance", "hartung"):
        model = load_model(name)
        pwsys.simulate(model, 0.3, dt_out=1e-2, sensitivity=True)
        pwsys.steady_state(model)
    pwsys.sweep(load_model("ferri_heck"), "omega", [0.9, 1.0])
    pwsys.boundaries(load_model("driveline"), "f", 1.0, 20.0, num=20)
    pwsys.simulate(pwsys.loads(BALL), 2.0)
    pwsys.simulate(pwsys.loads(FAST_RELAY), 2.0, t_out=np.array([0.5, 1.5]))
    pwsys.steady_state(pwsys.loads(ALTERNATOR))
    pwsys.simulate(load_model("driveline_smooth"), 0.01)


def test_no_notice_on_a_warm_cache(caplog: pytest.LogCaptureFixture) -> None:
    if not SESSION["warmed_up"] or SESSION["compiled_at_start"]:
        pytest.skip("the cache was cold at the session's start (or the warm-up was skipped): "
                    "this process has given its one notice already")
    caplog.set_level(logging.INFO, logger="pwsys")
    assert pwsys.warmup() >= 0.0
    workload()
    notices = [r for r in caplog.records if r.name == "pwsys" and NOTICE in r.getMessage()]
    assert notices == []


SCRIPT = textwrap.dedent("""
    import json, logging, os, sys, threading, time
    from numba.core import event

    compiled = []

    class Count(event.Listener):
        def on_start(self, ev):
            disp = (ev.data or {}).get("dispatcher")
            module = getattr(getattr(disp, "py_func", None), "__module__", "") or ""
            if module.startswith("pwsys."):
                compiled.append(module)

        def on_end(self, ev):
            pass

    event.register("numba:compile", Count())
    logging.basicConfig(stream=sys.stderr, level=logging.INFO, format="LOG %(name)s %(message)s")
    import pwsys

    enough = int(sys.argv[1])
    done = threading.Event()

    def work():
        __WORK__
        done.set()

    start = time.monotonic()
    threading.Thread(target=work, daemon=True).start()
    while not done.is_set() and len(compiled) < enough and time.monotonic() - start < 600:
        time.sleep(0.02)
    print(json.dumps({"compiled": len(compiled), "done": done.is_set()}), flush=True)
    sys.stderr.flush()
    os._exit(0)
""")


def run_script(tmp_path: Path, work: str, enough: int, *args: str,
               cache: Path | None = None) -> tuple[dict, str]:
    """Run ``work`` in a fresh interpreter (``sys.executable``, the installed package) and
    return how many pwsys functions numba compiled, and standard error."""
    env = dict(os.environ)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    script = tmp_path / "notice.py"
    script.write_text(SCRIPT.replace("__WORK__", work))
    proc = subprocess.run([sys.executable, str(script), str(enough), *args],
                          capture_output=True, text=True, timeout=900, cwd=tmp_path, env=env,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1]), proc.stderr


@pytest.mark.subprocess
def test_no_notice_in_a_fresh_process_on_the_warm_cache(tmp_path: Path) -> None:
    if not SESSION["warmed_up"]:
        pytest.skip("the warm-up was skipped: the cache may be cold")
    work = ("m = pwsys.load(sys.argv[2]); pwsys.simulate(m, 1.0, sensitivity=True); "
            "pwsys.steady_state(m); pwsys.sweep(m, 'f', [5.0, 6.0])")
    info, err = run_script(tmp_path, work, 10**6, load_model("driveline").file)
    assert info == {"compiled": 0, "done": True}, err
    assert NOTICE not in err


@pytest.mark.slow
@pytest.mark.subprocess
def test_one_notice_when_numba_compiles(tmp_path: Path) -> None:
    cache = tmp_path / "empty_numba_cache"
    cache.mkdir()
    work = ("m = pwsys.build({'model': 'tiny', 'states': {'x': None}, 'flow': {'x': '-x'}, "
            "'modes': {'a': {'terminal': True}}, 'initial': {'mode': 'a', 'state': {'x': 1}}}); "
            "pwsys.simulate(m, 1.0)")
    info, err = run_script(tmp_path, work, 4, cache=cache)
    assert info["compiled"] >= 4, (info, err)
    lines = [ln for ln in err.splitlines() if NOTICE in ln]
    assert len(lines) == 1, err
    assert lines[0].startswith("LOG pwsys pwsys: compiling the numba kernel"), err
    assert any(cache.rglob("*.nbi")) or any(cache.rglob("*.nbc"))  # the cache is where it says


def test_the_warmups_second_process_compiles_what_the_analyses_use() -> None:
    """``pwsys.warmup`` has a second process compile the orbit statistics, Newton's step and
    the Floquet multipliers on synthetic arguments: worth it only if those are the argument
    types the analyses pass. After real steady states, a sweep and a continuation here,
    those synthetic calls add no signature to any of the functions."""
    from pwsys.analysis import shooting, stats
    from pwsys.warmup import statistics

    model = load_model("driveline")
    pwsys.steady_state(model, params={"f": 7.0})
    pwsys.sweep(model, "f", [6.0, 7.0])
    pwsys.continuation(model, "f", 6.0, 6.3, max_points=4)
    compiled = [getattr(m, n) for m in (stats, shooting) for n in dir(m)
                if hasattr(getattr(m, n), "signatures") and getattr(m, n).signatures]
    before = {f: len(f.signatures) for f in compiled}
    statistics()
    assert {f: len(f.signatures) for f in compiled} == before
