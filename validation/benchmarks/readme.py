"""Put the benchmark's tables into the README, between two marker comments.

Only the text between ``<!-- bench:begin -->`` and ``<!-- bench:end -->`` is
replaced, so the rest of the README (its first code block above all) is left
exactly as it is.
"""

from __future__ import annotations

from pathlib import Path

BEGIN, END = "<!-- bench:begin -->", "<!-- bench:end -->"


def _split(path: str | Path) -> tuple[str, str]:
    """The text before the begin marker and from the end marker on.

    Raises
    ------
    ValueError
        The file does not hold the two markers, in order, once each.
    """
    text = Path(path).read_text(encoding="utf-8")
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise ValueError(f"{path}: needs one '{BEGIN}' line followed by one '{END}' line")
    head, rest = text.split(BEGIN, 1)
    return head, END + rest.split(END, 1)[1]


def check(path: str | Path) -> None:
    """Raise ``ValueError`` (or ``OSError``) now if :func:`update` would fail later."""
    _split(path)


def update(path: str | Path, block: str) -> None:
    """Replace the marked block of ``path`` with ``block``."""
    head, tail = _split(path)
    tmp = Path(path).with_suffix(".tmp")
    tmp.write_text(f"{head}{BEGIN}\n{block.rstrip()}\n{tail}", encoding="utf-8")
    tmp.replace(path)
