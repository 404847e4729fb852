"""Errors a user can act on.

Every problem found in a model file is a :class:`Diagnostic` that names the
file and line; :class:`ModelError` carries one or more of them and prints as
``FILE:LINE: message`` lines, the format editors and CI logs understand.
"""

from __future__ import annotations

from dataclasses import dataclass

MAX_MESSAGE = 400  # characters of a diagnostic's message


@dataclass(frozen=True)
class Diagnostic:
    """One problem in a model file."""

    file: str
    line: int | None
    message: str

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}" if self.line else f"{self.file}"
        text = self.message
        if len(text) > MAX_MESSAGE:  # one line stays one line, whatever the file held
            text = text[: MAX_MESSAGE - 3] + "..."
        return f"{where}: {text}"


class PwsysError(Exception):
    """Base class of every error pwsys raises on purpose."""


class ModelError(PwsysError):
    """A model file is malformed; holds every diagnostic found."""

    def __init__(self, diagnostics: list[Diagnostic] | Diagnostic):
        if isinstance(diagnostics, Diagnostic):
            diagnostics = [diagnostics]
        self.diagnostics = list(diagnostics)
        super().__init__("\n".join(str(d) for d in self.diagnostics))


class ParameterError(PwsysError):
    """A parameter value given by the user (or derived from it) is unusable.

    ``line`` is the line of the parameter's declaration in the model file, if known.
    """

    def __init__(self, message: str, line: int | None = None):
        super().__init__(message)
        self.line = line


class SimulationError(PwsysError):
    """The engine could not continue (event loop, Zeno behaviour, bad state)."""


class Unexplored(Exception):  # noqa: N818 - a signal, not an error: never reaches a user
    """A run entered a composed model's combination not generated yet (``mode``).

    Not a :class:`PwsysError`: the analyses that catch those at one point must let it
    through to the call that took the model, which generates the combination and
    computes again (:func:`pwsys.core.numeric.exploring`).
    """

    def __init__(self, mode: str):
        super().__init__(mode)
        self.mode = mode

    def __str__(self) -> str:
        return (f"combination {self.mode} of a composed model is not generated yet (an "
                "analysis or run of the loaded model generates it)")
