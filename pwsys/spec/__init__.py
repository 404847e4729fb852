"""Model files (or Python mappings) -> checked, compiled models."""

from __future__ import annotations

import copy
import functools
import numbers
import os
from collections.abc import Mapping
from typing import Any

from ..errors import Diagnostic, ModelError
from .compile import CompiledModel, compile_spec
from .library import model_path
from .loader import Document, parse_yaml, read_text
from .model_spec import ModelSpec, build_spec, schema

__all__ = ["CompiledModel", "ModelSpec", "build", "load", "loads", "schema"]


def load(path: str | os.PathLike[str]) -> CompiledModel:
    """Load, validate and compile a model file, or a bundled model by name
    (``pwsys.load("driveline")``; :func:`pwsys.spec.library.bundled` lists them).

    Raises
    ------
    pwsys.errors.ModelError
        With every problem found, each printed as ``FILE:LINE: message``.
    """
    name = model_path(path)
    return loads(read_text(name), file=name)


def loads(text: str, file: str = "<string>") -> CompiledModel:
    """Like :func:`load`, from YAML text.

    The same text (and file name) compiled again in this process returns the model
    already compiled (the :data:`RECENT` most recent are kept): checking and compiling
    symbolically takes about half a second. Nothing that uses a compiled model changes
    what it computes; a composed model grows as runs reach its combinations, which
    the next user of the same object finds generated.
    """
    return _compiled(text, file)


RECENT = 16  # compiled models kept for texts loaded again


@functools.lru_cache(maxsize=RECENT)
def _compiled(text: str, file: str) -> CompiledModel:
    return compile_spec(build_spec(parse_yaml(text, file)))


def build(model: Mapping[str, Any], name: str = "<python>") -> CompiledModel:
    """Like :func:`load`, from a Python mapping with the model file's structure.

    The mapping is what a model file holds once read (the same keys, the same
    expressions as strings or numbers); it is checked exactly as a file is, and
    errors name ``name`` instead of a file and line.
    """
    if not isinstance(model, Mapping):
        raise ModelError(Diagnostic(name, None, f"a model is a mapping, not "
                                                f"{type(model).__name__}"))
    return compile_spec(build_spec(Document(file=name, data=_plain(model, name))))


def _plain(value: Any, name: str) -> Any:
    """A copy of ``value`` made of dicts, lists, strings, numbers, booleans and None."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v, name) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v, name) for v in value]
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    if hasattr(value, "item"):  # a numpy scalar
        return _plain(value.item(), name)
    raise ModelError(Diagnostic(name, None, f"unsupported value {copy.copy(value)!r} of type "
                                            f"{type(value).__name__} in the model mapping"))
