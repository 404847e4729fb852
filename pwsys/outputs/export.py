"""Trajectories to JSON and CSV."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping
from typing import IO, Any

from ..core.trajectory import Trajectory


def _num(v: float) -> float | str | None:
    v = float(v)
    if math.isfinite(v):
        return v
    return None if math.isnan(v) else ("inf" if v > 0 else "-inf")


def with_unit(name: str, units: Mapping[str, str], label: str | None = None) -> str:
    """A column or axis label: ``label`` (default the name), and the name's unit in
    brackets if the model gives one (``delta2 [rad]``, ``delta2_max [rad]``)."""
    unit = units.get(name)
    return (label or name) + (f" [{unit}]" if unit else "")


def trajectory_dict(traj: Trajectory, model_name: str) -> dict[str, Any]:
    """The JSON document of a run.

    Keys: ``model``, ``parameters``, ``units`` (of the parameters, states, inputs and
    outputs that declare one), ``status``, ``message``, ``zeno_time`` (where
    transitions accumulate, for status ``zeno``; else null), ``transitions``
    (``t``, ``source``, ``target``, ``name``, ``guard``, ``direction``,
    ``guard_value``, ``condition``, ``condition_value``, ``immediate``,
    ``alternatives``, ``state_before`` and ``state_after``: the names of
    :class:`~pwsys.core.trajectory.Transition`) and
    ``samples`` (``t``, ``mode`` and one array per state and output).
    """
    names = traj.state_names
    transitions = []
    for tr in traj.transitions:
        transitions.append({
            "t": tr.t, "source": tr.source, "target": tr.target, "name": tr.name,
            "guard": tr.guard, "direction": tr.direction, "guard_value": tr.guard_value,
            "condition": tr.condition, "condition_value": tr.condition_value,
            "immediate": tr.immediate, "alternatives": list(tr.alternatives),
            "state_before": {n: _num(v) for n, v in zip(names, tr.state_before, strict=True)},
            "state_after": {n: _num(v) for n, v in zip(names, tr.state_after, strict=True)},
        })
    samples: dict[str, Any] = {"t": traj.t.tolist(),
                               "mode": [traj.mode_names[i] for i in traj.mode]}
    for k, n in enumerate(names):
        samples[n] = [_num(v) for v in traj.x[:, k]]
    for k, n in enumerate(traj.output_names):
        samples[n] = [_num(v) for v in traj.y[:, k]]
    if traj.regions:  # a composed model: the mode track of each element
        samples["element_modes"] = traj.element_modes()
    return {
        "model": model_name,
        "parameters": traj.parameters,
        "units": dict(traj.units),
        "status": traj.status,
        "message": traj.message,
        "zeno_time": None if traj.zeno_time is None else _num(traj.zeno_time),
        "final": {"t": traj.final_time, "mode": traj.mode_names[traj.final_mode],
                  "state": {n: _num(v) for n, v in zip(names, traj.final_state, strict=True)}},
        "transitions": transitions,
        "samples": samples,
    }


def jsonable(value: Any) -> Any:
    """``value`` with numpy scalars made plain and non-finite floats made JSON-safe."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (bool, str)) or value is None:
        return value
    if hasattr(value, "item") and not hasattr(value, "__len__"):
        value = value.item()
    if isinstance(value, float):
        return _num(value)
    return value


FORMAT = 2  # of the JSON documents: 2 = transitions as source/target/state_before/after


def write_json(doc: dict[str, Any], fh: IO[str]) -> None:
    """Write a JSON document (no NaN literals: NaN is null, infinities are strings), with
    ``"pwsys": {"version": ..., "format": FORMAT}`` first: what wrote it, in which
    format."""
    from .. import __version__

    stamped = {"pwsys": {"version": __version__, "format": FORMAT}, **doc}
    json.dump(jsonable(stamped), fh, allow_nan=False)
    fh.write("\n")


def write_csv(traj: Trajectory, fh: IO[str] | io.StringIO) -> None:
    """Samples as CSV: ``t, mode, states..., outputs...`` (a header cell carries the unit:
    ``t [s]``, ``delta2 [rad]``)."""
    w = csv.writer(fh)
    units = {"t": "s", **traj.units}
    w.writerow([with_unit(c, units) for c in ("t", "mode", *traj.state_names,
                                              *traj.output_names)])
    for i in range(len(traj.t)):
        w.writerow([repr(float(traj.t[i])), traj.mode_names[traj.mode[i]],
                    *(repr(float(v)) for v in traj.x[i]),
                    *(repr(float(v)) for v in traj.y[i])])


@contextlib.contextmanager
def atomic_open(path: str, mode: str = "w") -> Iterator[IO[Any]]:
    """Write ``path`` through a temporary file renamed into place on success.

    A crash, Ctrl-C or SIGTERM mid-write leaves the previous file (or none), never
    a truncated one, and no temporary file. A symbolic link is written through (its
    target is replaced, the link stays); a target that is not a regular file (a
    device such as ``/dev/null``, a FIFO) is written in place, never replaced.
    """
    kwargs = {} if "b" in mode else {"encoding": "utf-8", "newline": ""}
    path = os.path.realpath(path)
    if os.path.exists(path) and not os.path.isfile(path):
        with open(path, mode, **kwargs) as fh:
            yield fh
        return
    folder = os.path.dirname(path)
    fd, tmp = tempfile.mkstemp(prefix=".pwsys-", suffix=".tmp", dir=folder)
    # mkstemp makes the file private (0600); results get the usual permissions.
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)
    try:
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
