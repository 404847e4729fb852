"""Sweep checkpoints: every finished chunk of points survives Ctrl-C and dead workers.

A checkpoint is a JSON-lines file: a header that identifies the sweep (the
model's fingerprint, parameter, values, family, tolerances, and the pwsys
version and engine that computed it), then one line per finished chunk.
``--resume`` reads it back, refuses a checkpoint of another sweep (or of
another engine), and recomputes only the chunks that are missing (or whose
values are not the header's). Each line is flushed and synced when written, so
a crash loses at most the chunk in progress; a torn last line is cut off on
resume. The file is locked while a sweep uses it: a second sweep on the same
checkpoint is refused.
"""

from __future__ import annotations

import json
import os
from typing import Any

from ..errors import PwsysError

try:
    import fcntl
except ImportError:  # not POSIX: no lock
    fcntl = None  # type: ignore[assignment]

VERSION = 2
ENGINE = "kernel"  # the one exact engine; a checkpoint of another engine is not resumed


def sweep_header(fingerprint: str, parameter: str, values: list[float],
                 family: list[dict[str, Any]], n_max: int, tol: float,
                 chunk: int, method: str | None = None, max_wall: float | None = None,
                 max_events: int | None = None, starts: int | None = None) -> dict[str, Any]:
    """What identifies a sweep: a checkpoint only resumes the same one, computed by the
    same engine and pwsys version (points of two engines are never mixed)."""
    from .. import __version__

    return {"pwsys_sweep_checkpoint": VERSION, "pwsys": __version__, "engine": ENGINE,
            "model_sha256": fingerprint,
            "parameter": parameter, "values": [float(v) for v in values],
            "family": [{k: str(v) for k, v in f.items()} for f in family],
            "n_max": n_max, "tol": tol, "chunk": chunk, "method": method,
            "max_wall": max_wall, "max_events": max_events, "starts": starts}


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
        if resume and not os.path.exists(path):
            raise PwsysError(f"--resume: no checkpoint at '{path}'")
        # Opened without truncating, then locked: a second sweep on the same checkpoint
        # is refused before it can touch the first one's file.
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        self._fh = os.fdopen(fd, "r+", encoding="utf-8", newline="\n")
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                self._fh.close()
                raise PwsysError(f"checkpoint '{path}' is in use by another running sweep; "
                                 "give this one its own --checkpoint") from None
        if resume:
            self._read(header)
        else:
            self._fh.truncate(0)
            self._write(header)

    def _read(self, header: dict[str, Any]) -> None:
        text = self._fh.read()
        # A last line without its newline was being written when the run died: cut it
        # off, so the next chunk starts a line of its own.
        end = text.rfind("\n") + 1
        lines = text[:end].splitlines()
        try:
            found = json.loads(lines[0]) if lines else None
        except json.JSONDecodeError:
            found = None
        if found != header:
            self._fh.close()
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
                self.chunks[(rec["curve"], rec["chunk"])] = rec["points"]
            except (json.JSONDecodeError, KeyError, TypeError):
                continue  # a damaged line: its chunk is computed again
        self._fh.seek(end)
        self._fh.truncate(end)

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
        if remove:
            os.unlink(self.path)  # while locked: no other sweep has it open
        self._fh.close()
