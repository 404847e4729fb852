"""The bundled models, shipped with pwsys as the package ``pwsys.models``.

A model is named by its file (``models/driveline.yaml``) or, for a bundled
one, by its name (``driveline``): :func:`model_path` turns either into the
file to read, so ``pwsys.load("driveline")`` and ``pwsys simulate driveline``
work from any directory after ``pip install``. A file that exists always wins
over a bundled name.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import Diagnostic, ModelError
from .loader import parse_yaml, read_text

SUFFIX = ".yaml"


def bundled() -> dict[str, Path]:
    """The bundled models by name, sorted: ``{"bilinear": Path(...), ...}``."""
    root = resources.files("pwsys.models")
    files = sorted(p for p in root.iterdir() if p.name.endswith(SUFFIX))
    return {p.name[: -len(SUFFIX)]: Path(os.fspath(p)) for p in files}


def model_path(model: str | os.PathLike[str]) -> str:
    """The file of ``model``: itself if it exists; else the bundled model of that name
    (``driveline`` or ``driveline.yaml``, no directory part).

    Raises
    ------
    pwsys.errors.ModelError
        If it is neither a file nor a bundled model (naming the bundled ones).
    """
    name = os.fspath(model)
    if os.path.lexists(name):
        return name
    if os.sep not in name and (os.altsep is None or os.altsep not in name):
        stem = name[: -len(SUFFIX)] if name.endswith(SUFFIX) else name
        found = bundled().get(stem)
        if found is not None:
            return os.fspath(found)
        raise ModelError(Diagnostic(name, None, (
            f"cannot read file: no such file, and no bundled model of that name (bundled: "
            f"{', '.join(bundled())}; `pwsys models` lists them)")))
    return name  # a path that does not exist: read_text says so


def catalogue() -> list[dict[str, Any]]:
    """Name, file, one-line description and source of every bundled model (read from
    the files' top-level ``description`` and ``source``; nothing is compiled)."""
    out = []
    for name, path in bundled().items():
        data = parse_yaml(read_text(path), os.fspath(path)).data
        data = data if isinstance(data, dict) else {}
        out.append({"name": name, "file": os.fspath(path),
                    "description": " ".join(str(data.get("description", "")).split()),
                    "source": " ".join(str(data.get("source", "")).split())})
    return out


__all__ = ["bundled", "catalogue", "model_path"]
