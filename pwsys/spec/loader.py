"""YAML text -> plain data with the line of every value.

The loader never constructs arbitrary Python objects: it composes the YAML
node tree with PyYAML's safe composer and converts nodes itself, so that

* every value keeps the line it came from (errors name ``FILE:LINE``);
* duplicate keys are an error instead of a silent overwrite;
* ``yes/no/on/off`` stay strings (only ``true``/``false`` are booleans);
* aliases are followed with a node budget, so an alias bomb is refused in
  bounded time and memory;
* a file larger than :data:`MAX_FILE_BYTES` is refused before it is read.
"""

from __future__ import annotations

import os
import re
import stat
from dataclasses import dataclass, field
from typing import Any

import yaml

from ..errors import Diagnostic, ModelError

MAX_FILE_BYTES = 2_000_000
MAX_NODES = 50_000

Path = tuple[Any, ...]


class _Loader(yaml.SafeLoader):
    """Safe loader with YAML 1.2 booleans and no timestamps."""


# Drop the YAML 1.1 bool and timestamp resolvers, then allow only true/false.
_Loader.yaml_implicit_resolvers = {
    key: [(tag, rx) for tag, rx in rules
          if tag not in ("tag:yaml.org,2002:bool", "tag:yaml.org,2002:timestamp")]
    for key, rules in yaml.SafeLoader.yaml_implicit_resolvers.copy().items()
}
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)


@dataclass
class Document:
    """Parsed YAML with the source line of every value (1-based)."""

    file: str
    data: Any
    lines: dict[Path, int] = field(default_factory=dict)

    def line(self, path: Path) -> int | None:
        """Line of the value at ``path``, or of its nearest enclosing value."""
        path = tuple(path)
        while True:
            if path in self.lines:
                return self.lines[path]
            if not path:
                return None
            path = path[:-1]

    def error(self, path: Path, message: str) -> Diagnostic:
        """A diagnostic located at ``path``."""
        return Diagnostic(self.file, self.line(path), message)


def read_text(path: str | os.PathLike[str]) -> str:
    """Read a model file, refusing huge, unreadable or non-regular files (a device such
    as ``/dev/zero``, a FIFO that would block) with a clear error."""
    name = os.fspath(path)
    try:
        st = os.stat(name)
    except OSError as exc:
        raise ModelError(Diagnostic(name, None, f"cannot read file: {exc.strerror}")) from None
    if stat.S_ISDIR(st.st_mode):
        raise ModelError(Diagnostic(name, None, "cannot read file: it is a directory"))
    if not stat.S_ISREG(st.st_mode):
        raise ModelError(Diagnostic(name, None, "cannot read file: not a regular file (a "
                                                "device, FIFO or socket)"))
    if st.st_size > MAX_FILE_BYTES:
        raise ModelError(Diagnostic(
            name, 1, f"file is {st.st_size / 1e6:.1f} MB; model files are limited to "
                        f"{MAX_FILE_BYTES / 1e6:.0f} MB"))
    try:
        with open(name, encoding="utf-8") as fh:
            text = fh.read(MAX_FILE_BYTES + 1)  # bounded even if the file grows meanwhile
        if len(text) > MAX_FILE_BYTES:
            raise ModelError(Diagnostic(name, 1, "model files are limited to "
                                                 f"{MAX_FILE_BYTES / 1e6:.0f} MB"))
        return text
    except UnicodeDecodeError:
        raise ModelError(Diagnostic(name, 1, "file is not UTF-8 text")) from None
    except OSError as exc:
        raise ModelError(Diagnostic(name, None, f"cannot read file: {exc.strerror}")) from None


def parse_yaml(text: str, file: str = "<string>") -> Document:
    """Parse YAML text into a :class:`Document`.

    Raises
    ------
    ModelError
        On a syntax error, duplicate key, non-scalar key, multiple documents,
        or a document that expands beyond :data:`MAX_NODES` nodes.
    """
    if len(text.encode("utf-8", "ignore")) > MAX_FILE_BYTES:
        raise ModelError(Diagnostic(file, 1, "model text is too large"))
    try:
        loader = _Loader(text)
    except yaml.reader.ReaderError as exc:
        line = text[: exc.position].count("\n") + 1
        raise ModelError(Diagnostic(file, line, f"YAML error: {_yaml_problem(exc)}")) from None
    try:
        root = loader.get_single_node()
    except yaml.MarkedYAMLError as exc:
        what = exc.problem or exc.context or "invalid YAML"
        context = exc.context or ""
        if exc.context_mark is not None and context.startswith("while parsing a flow"):
            # An unclosed bracket: point at where it was opened.
            what += f" ({context[6:]} opened here)"
            line = exc.context_mark.line + 1
        else:
            line = _yaml_line(exc)
        raise ModelError(Diagnostic(file, line, f"YAML syntax error: {what}")) from None
    except yaml.YAMLError as exc:
        raise ModelError(Diagnostic(file, _yaml_line(exc), f"YAML error: {_yaml_problem(exc)}")
                         ) from None
    except RecursionError:  # the YAML composer recurses once per nesting level
        raise ModelError(Diagnostic(file, None, "YAML nesting is far deeper than 64 levels"
                                    )) from None
    finally:
        loader.dispose()
    doc = Document(file=file, data=None)
    if root is None or (isinstance(root, yaml.ScalarNode) and root.tag.endswith(":null")):
        raise ModelError(Diagnostic(file, 1, "the file holds no model (it is empty)"))
    budget = [MAX_NODES]
    doc.data = _convert(root, (), doc, loader, budget, depth=0)
    return doc


def _convert(node: yaml.Node, path: Path, doc: Document, loader: _Loader,
             budget: list[int], depth: int) -> Any:
    budget[0] -= 1
    if budget[0] < 0:
        raise ModelError(doc.error((), f"document expands to more than {MAX_NODES} nodes "
                                       "(an alias bomb?)"))
    if depth > 64:
        raise ModelError(Diagnostic(doc.file, node.start_mark.line + 1,
                                    "YAML nesting is deeper than 64 levels"))
    doc.lines.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, (yaml.MappingNode, yaml.SequenceNode)) and node.tag not in (
            "tag:yaml.org,2002:map", "tag:yaml.org,2002:seq"):
        raise ModelError(Diagnostic(doc.file, node.start_mark.line + 1,
                                    f"unsupported YAML tag '{node.tag}'"))
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Any] = {}
        for key_node, value_node in node.value:
            line = key_node.start_mark.line + 1
            if not isinstance(key_node, yaml.ScalarNode):
                raise ModelError(Diagnostic(doc.file, line, "mapping keys must be plain names"))
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise ModelError(Diagnostic(doc.file, line, "YAML merge keys ('<<') are not "
                                                            "supported in model files"))
            key = str(key_node.value)
            if key in out:
                first = doc.lines.get(path + (key,))
                raise ModelError(Diagnostic(doc.file, line,
                                            f"duplicate key '{key}' (first defined on line "
                                            f"{first})"))
            doc.lines[path + (key,)] = line
            out[key] = _convert(value_node, path + (key,), doc, loader, budget, depth + 1)
            doc.lines[path + (key,)] = line
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_convert(item, path + (i,), doc, loader, budget, depth + 1)
                for i, item in enumerate(node.value)]
    return _scalar(node, loader, doc)


def _scalar(node: yaml.ScalarNode, loader: _Loader, doc: Document) -> Any:
    tag = node.tag
    try:
        if tag == "tag:yaml.org,2002:int":
            if len(node.value) > 40:
                raise ModelError(Diagnostic(doc.file, node.start_mark.line + 1,
                                            "integer literal is too long"))
            return loader.construct_yaml_int(node)
        if tag == "tag:yaml.org,2002:float":
            return loader.construct_yaml_float(node)
        if tag == "tag:yaml.org,2002:bool":
            return loader.construct_yaml_bool(node)
        if tag == "tag:yaml.org,2002:null":
            return None
        if tag == "tag:yaml.org,2002:str":
            return str(node.value)
    except (ValueError, yaml.YAMLError):
        pass
    raise ModelError(Diagnostic(doc.file, node.start_mark.line + 1,
                                f"unsupported YAML value with tag '{tag}'"))


def _yaml_line(exc: yaml.YAMLError) -> int | None:
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    return None if mark is None else mark.line + 1


def _yaml_problem(exc: yaml.YAMLError) -> str:
    if isinstance(exc, yaml.reader.ReaderError):
        return f"unacceptable character #x{exc.character:04x} in the file"
    return getattr(exc, "problem", None) or str(exc).splitlines()[0]
