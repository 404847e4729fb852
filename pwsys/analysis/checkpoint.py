"""Sweep checkpoints: every finished chunk of points survives Ctrl-C and dead workers.

A checkpoint is a JSON-lines file: a header that identifies the sweep (the
model's fingerprint, parameter, values, family, tolerances, and the pwsys
version and engine that computed it), then one line per finished chunk.
``--resume`` reads it back, refuses a checkpoint of another sweep (or of
another engine), and recomputes only the chunks that are missing. Each line is flushed and synced
when written, so a crash loses at most the chunk in progress.
"""

from __future__ import annotations

import json
import os
from typing import Any

from ..errors import PwsysError

VERSION = 2
ENGINE = "kernel"  # the one exact engine; a checkpoint of another engine is not resumed


def sweep_header(fingerprint: str, parameter: str, values: list[float],
                 family: list[dict[str, Any]], n_max: int, tol: float,
                 chunk: int, method: str | None = None) -> dict[str, Any]:
    """What identifies a sweep: a checkpoint only resumes the same one, computed by the
    same engine and pwsys version (points of two engines are never mixed)."""
    from .. import __version__

    return {"pwsys_sweep_checkpoint": VERSION, "pwsys": __version__, "engine": ENGINE,
            "model_sha256": fingerprint,
            "parameter": parameter, "values": [float(v) for v in values],
            "family": [{k: str(v) for k, v in f.items()} for f in family],
            "n_max": n_max, "tol": tol, "chunk": chunk, "method": method}


def _sweep_of(header: dict[str, Any]) -> dict[str, Any]:
    """What a header says about the sweep itself, without who computed it."""
    return {k: v for k, v in header.items() if k not in ("engine", "pwsys")}


class Checkpoint:
    """Finished sweep chunks on disk.

    Parameters
    ----------
    path : str
        The JSON-lines file.
    header : dict
        From :func:`sweep_header`.
    resume : bool
        Continue an existing checkpoint (which must match ``header``);
        otherwise start a new one, replacing any old file.
    """

    def __init__(self, path: str, header: dict[str, Any], resume: bool):
        self.path = path
        self.chunks: dict[tuple[int, int], list[dict[str, Any]]] = {}
        if resume:
            if not os.path.exists(path):
                raise PwsysError(f"--resume: no checkpoint at '{path}'")
            self._read(header)
            self._fh = open(path, "a", encoding="utf-8")
        else:
            self._fh = open(path, "w", encoding="utf-8")
            self._write(header)

    def _read(self, header: dict[str, Any]) -> None:
        with open(self.path, encoding="utf-8") as fh:
            lines = fh.read().splitlines()
        try:
            found = json.loads(lines[0]) if lines else None
        except json.JSONDecodeError:
            found = None
        if found != header:
            what = "another sweep (model, parameter, values or options differ)"
            if isinstance(found, dict) and _sweep_of(found) == _sweep_of(header):
                what = (f"another engine or pwsys version (written by "
                        f"{found.get('engine', 'an older engine')} of pwsys "
                        f"{found.get('pwsys', '< 0.2')}; its points would mix with this one's)")
            raise PwsysError(f"checkpoint '{self.path}' belongs to {what}; remove it or drop "
                             "--resume")
        for line in lines[1:]:
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue  # the line being written when the run died
            self.chunks[(rec["curve"], rec["chunk"])] = rec["points"]

    def _write(self, record: dict[str, Any]) -> None:
        self._fh.write(json.dumps(record, allow_nan=True) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def add(self, curve: int, chunk: int, points: list[dict[str, Any]]) -> None:
        """Record a finished chunk."""
        self.chunks[(curve, chunk)] = points
        self._write({"curve": curve, "chunk": chunk, "points": points})

    def close(self, remove: bool = False) -> None:
        """Close the file; ``remove`` it once the sweep's results are written."""
        self._fh.close()
        if remove:
            os.unlink(self.path)
