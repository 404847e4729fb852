"""Sweeps of a model built in Python (no file), in this process, in local processes and on
a Dask cluster, and resumed from checkpoints.

The model is a mapping handed to ``pwsys.build``: there is no file a worker
could read, so a sweep can only work by shipping the numeric model. Whatever
runs the chunks -- this process, ``workers=2`` local processes, a
``dask.distributed.LocalCluster`` of two worker processes (its executor) --
the result is the same to the bit, and each point is the steady state found
at its value.

Checkpoints (``pwsys.analysis.checkpoint``): a sweep interrupted after its
first chunk resumes from the file, recomputes only the missing chunks and
gives the uninterrupted sweep's result to the bit; the file is refused for
another model, other fixed parameters, other values or another engine.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

import pwsys
from pwsys.analysis.checkpoint import Checkpoint, sweep_header

# A forced mass on a spring with a Coulomb contact, written in Python.
MODEL = {
    "model": "python_block",
    "parameters": {"m": {"value": 1.0, "positive": True}, "k": 100.0, "c": 0.5,
                   "Fs": 2.0, "F": 5.0, "w": {"value": 10.0, "positive": True}},
    "states": {"x": None, "v": None},
    "inputs": {"u": "F*sin(w*t)"},
    "definitions": {"Fnet": "u - k*x"},
    "flow": {"x": "v", "v": "(u - k*x - c*v - Ff)/m"},
    "outputs": {"Ff": "Ff", "energy": "m*v**2/2 + k*x**2/2"},
    "initial": {"mode": "stick"},
    "modes": {
        "stick": {"definitions": {"Ff": "Fnet"}, "flow": {"x": 0, "v": 0},
                  "transitions": [{"to": "slip_pos", "guard": "Fnet - Fs", "direction": "rising"},
                                  {"to": "slip_neg", "guard": "Fnet + Fs",
                                   "direction": "falling"}]},
        "slip_pos": {"definitions": {"Ff": "Fs"},
                     "transitions": [{"to": "stick", "guard": "v", "direction": "falling",
                                      "reset": {"v": 0}}]},
        "slip_neg": {"definitions": {"Ff": "-Fs"},
                     "transitions": [{"to": "stick", "guard": "v", "direction": "rising",
                                      "reset": {"v": 0}}]},
    },
}
VALUES = np.linspace(0.5, 9.5, 10)  # the forcing amplitude F: pure stick below Fs
FIXED = {"Fs": 2.0, "w": 8.0}
CHUNK = 4


@pytest.fixture(scope="module")
def model() -> pwsys.CompiledModel:
    return pwsys.build(MODEL, "python_block")


@pytest.fixture(scope="module")
def serial(model) -> pwsys.SweepResult:
    res = pwsys.sweep(model, "F", VALUES, params=FIXED, chunk=CHUNK)
    assert all(p.converged for p in res.points)
    assert {p.transitions_per_period > 0 for p in res.points} == {True, False}
    return res


def test_a_built_model_sweeps(model, serial) -> None:
    assert model.file == "python_block" and serial.model == "python_block"
    for p in serial.points[::3]:
        cold = pwsys.steady_state(model, params={**FIXED, "F": p.value})
        assert p.sequence == list(cold.sequence)
        # (two orbits converged to the periodicity tolerance 1e-10 independently)
        assert p.outputs["x"]["max"] == pytest.approx(cold.outputs["x"].max, rel=1e-8,
                                                      abs=1e-12)


@pytest.mark.subprocess
def test_local_processes_give_the_same_sweep(model, serial) -> None:
    parallel = pwsys.sweep(model, "F", VALUES, params=FIXED, chunk=CHUNK, workers=2)
    assert parallel.as_dict() == serial.as_dict()


@pytest.mark.subprocess
def test_a_regime_map_on_local_processes_is_the_serial_one(model) -> None:
    """The rows of a map share one set of workers, side by side: the same map, and the
    progress counts every point once, up to the total."""
    grid = (VALUES[::3], [1.5, 2.0, 3.0])
    serial = pwsys.regimes(model, "F", *grid[:1], "Fs", grid[1], params={"w": 8.0})
    seen: list[tuple[int, int]] = []
    parallel = pwsys.regimes(model, "F", *grid[:1], "Fs", grid[1], params={"w": 8.0},
                             workers=2, progress=lambda d, t: seen.append((d, t)))
    assert parallel.as_dict() == serial.as_dict()
    assert len(serial.regimes) >= 2
    assert seen[-1] == (12, 12) and all(d <= t for d, t in seen)


_REAL_RUN_CHUNK = None
_DIED: list = []


def dies_once(*a, **k):
    """``run_chunk`` whose first call in a worker of the first pool kills that worker
    (module level: the pool pickles it by name; forked workers see these globals)."""
    if not _DIED[0].exists():
        _DIED[0].write_text("x")
        os._exit(1)
    return _REAL_RUN_CHUNK(*a, **k)


@pytest.mark.subprocess
def test_a_regime_map_survives_a_worker_that_dies(model, tmp_path, monkeypatch) -> None:
    import pwsys.analysis.sweep as sweep_mod

    global _REAL_RUN_CHUNK
    grid = (VALUES[::3], [1.5, 2.0, 3.0])
    serial = pwsys.regimes(model, "F", *grid[:1], "Fs", grid[1], params={"w": 8.0})
    _REAL_RUN_CHUNK, _DIED[:] = sweep_mod.run_chunk, [tmp_path / "died"]
    monkeypatch.setattr(sweep_mod, "run_chunk", dies_once)
    parallel = pwsys.regimes(model, "F", *grid[:1], "Fs", grid[1], params={"w": 8.0},
                             workers=2)
    assert _DIED[0].exists()
    assert parallel.as_dict() == serial.as_dict()


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.dask
def test_dask_local_cluster_gives_the_same_sweep(model, serial, dask_cluster) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.Client(dask_cluster) as client:
        res = pwsys.sweep(model, "F", VALUES, params=FIXED, chunk=CHUNK,
                          executor=client.get_executor())
    assert res.as_dict() == serial.as_dict()


# --------------------------------------------------------------------- checkpoints
def header(model, values=VALUES, fixed=FIXED) -> dict:
    return sweep_header(model.fingerprint, "F", list(values), [fixed], 8, 1e-10, CHUNK)


def test_resume_gives_the_same_sweep_and_skips_finished_chunks(model, serial, tmp_path) -> None:
    path = str(tmp_path / "sweep.partial.jsonl")
    ckpt = Checkpoint(path, header(model), resume=False)
    full = pwsys.sweep(model, "F", VALUES, params=FIXED, chunk=CHUNK, checkpoint=ckpt)
    ckpt.close()
    assert full.as_dict() == serial.as_dict()
    lines = open(path, encoding="utf-8").read().splitlines()
    assert len(lines) == 1 + 3  # header, then one line per chunk of 4, 4 and 2 points
    assert json.loads(lines[0]) == json.loads(json.dumps(header(model)))
    # Interrupted after the first chunk, while the second was being written.
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines[:2]) + "\n" + lines[2][: len(lines[2]) // 2])
    ticks: list[int] = []
    ckpt = Checkpoint(path, header(model), resume=True)
    assert set(ckpt.chunks) == {(0, 0)}
    again = pwsys.sweep(model, "F", VALUES, params=FIXED, chunk=CHUNK, checkpoint=ckpt,
                        progress=lambda d, t: ticks.append(d))
    ckpt.close()
    assert again.as_dict() == serial.as_dict()
    assert ticks[0] == CHUNK  # the saved chunk counts as done before anything runs
    assert ticks[-1] == len(VALUES)
    # The saved chunk was taken as saved: a point altered in the file shows up as is.
    doc = json.loads(lines[1])
    doc["points"][0]["message"] = "from the checkpoint"
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(lines[0] + "\n" + json.dumps(doc) + "\n")
    ckpt = Checkpoint(path, header(model), resume=True)
    res = pwsys.sweep(model, "F", VALUES, params=FIXED, chunk=CHUNK, checkpoint=ckpt)
    ckpt.close(remove=True)
    assert res.points[0].message == "from the checkpoint"
    assert [p.as_dict() for p in res.points[1:]] == [p.as_dict() for p in serial.points[1:]]
    assert not (tmp_path / "sweep.partial.jsonl").exists()


@pytest.mark.subprocess
def test_resume_with_local_processes(model, serial, tmp_path) -> None:
    path = str(tmp_path / "ckpt.jsonl")
    ckpt = Checkpoint(path, header(model), resume=False)
    part = pwsys.sweep(model, "F", VALUES, params=FIXED, chunk=CHUNK, checkpoint=ckpt)
    ckpt.close()
    lines = open(path, encoding="utf-8").read().splitlines()
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join([lines[0], lines[2]]) + "\n")  # only the second chunk saved
    ckpt = Checkpoint(path, header(model), resume=True)
    res = pwsys.sweep(model, "F", VALUES, params=FIXED, chunk=CHUNK, checkpoint=ckpt,
                      workers=2)
    ckpt.close()
    assert res.as_dict() == part.as_dict() == serial.as_dict()


@pytest.mark.parametrize("change", ["model", "fixed", "values", "engine", "version"])
def test_a_checkpoint_of_another_sweep_is_refused(model, tmp_path, change: str) -> None:
    path = str(tmp_path / "ckpt.jsonl")
    Checkpoint(path, header(model), resume=False).close()
    if change == "model":
        other = pwsys.build({**MODEL, "parameters": {**MODEL["parameters"], "c": 0.6}})
        want = header(other)
    elif change == "fixed":
        want = header(model, fixed={"Fs": 2.1, "w": 8.0})
    elif change == "values":
        want = header(model, values=VALUES[:-1])
    else:
        want = header(model)
        saved = dict(want, **({"engine": "numpy"} if change == "engine" else
                              {"pwsys": "0.1.0"}))
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(json.dumps(saved) + "\n")
    with pytest.raises(pwsys.PwsysError, match="belongs to another") as exc:
        Checkpoint(path, want, resume=True)
    if change in ("engine", "version"):
        assert "engine or pwsys version" in str(exc.value)
    else:
        assert "another sweep" in str(exc.value)


def test_resume_needs_a_checkpoint(model, tmp_path) -> None:
    with pytest.raises(pwsys.PwsysError, match="no checkpoint"):
        Checkpoint(str(tmp_path / "missing.jsonl"), header(model), resume=True)
    # A new checkpoint replaces an old file.
    path = tmp_path / "old.jsonl"
    path.write_text("not a checkpoint\n")
    Checkpoint(str(path), header(model), resume=False).close()
    assert json.loads(path.read_text().splitlines()[0])["model_sha256"] == model.fingerprint


def test_a_sweep_longer_than_a_pack_is_its_parts_swept_apart(model) -> None:
    """A long sweep packs its parameter sets a block of whole chunks at a time (the
    memory of a block, not of the whole sweep); the blocks change nothing: the sweep is
    its two parts swept on their own, point for point."""
    from pwsys.core.options import SWEEP_PACK

    values = np.linspace(0.5, 1.9, SWEEP_PACK + 3 * CHUNK + 1)  # (sticking: quick points)
    whole = pwsys.sweep(model, "F", values, params=FIXED, chunk=CHUNK)
    parts = [pwsys.sweep(model, "F", values[:SWEEP_PACK], params=FIXED, chunk=CHUNK),
             pwsys.sweep(model, "F", values[SWEEP_PACK:], params=FIXED, chunk=CHUNK)]
    assert len(whole.points) == len(values) and all(p.converged for p in whole.points)
    assert [p.as_dict() for p in whole.points] == \
        [p.as_dict() for part in parts for p in part.points]
