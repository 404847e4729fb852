"""Print the README's table of bad inputs: what ``pwsys check`` says for each corpus file.

Run from the repository root: ``python -m validation.bad_input_table``.
"""

from __future__ import annotations

import contextlib
import io
import os
from pathlib import Path

from pwsys.cli import main

ROOT = Path(__file__).resolve().parents[1]


def rows() -> list[tuple[str, int, str]]:
    out = []
    for path in sorted((ROOT / "tests" / "bad_models").glob("*.yaml")):
        head = path.read_text(encoding="utf-8", errors="replace").splitlines()[:6]
        kind = next((ln.split(":", 1)[1].strip() for ln in head if ln.startswith("# kind:")),
                    path.stem)
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(["check", os.path.relpath(path, ROOT)])
        first = err.getvalue().strip().splitlines()[0]
        out.append((kind, rc, first.replace(os.path.relpath(path, ROOT), path.name)))
    return out


def code_cell(text: str, width: int = 160) -> str:
    """``text`` as a Markdown table cell in code style, cut to ``width`` characters."""
    text = text.replace("|", "\\|")
    if len(text) > width:
        text = text[: width - 3] + "..."
    return f"`{text}`"


def table() -> str:
    lines = ["| bad input | exit | what `pwsys check` prints (first line) |", "|---|---|---|"]
    for kind, rc, msg in rows():
        lines.append(f"| {kind} | {rc} | {code_cell(msg)} |")
    return "\n".join(lines)


if __name__ == "__main__":
    os.chdir(ROOT)
    print(table())
