"""One error root for everything drumc reports to a user.

Every user-facing error may carry a source span; ``format()`` renders the
``file:line:col: error: message`` header, the source line and a caret, the way
lark's ``UnexpectedInput.get_context`` builds its excerpt on demand.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar


@dataclass(frozen=True, slots=True)
class Span:
    """A place in a source file (1-based line and column)."""

    file: str
    line: int
    column: int
    end_line: int | None = None
    end_column: int | None = None
    # Source text is kept so the excerpt can be shown even for included files.
    text: str | None = field(default=None, compare=False, repr=False)

    def source_line(self) -> str | None:
        text = self.text
        if text is None:
            try:
                text = Path(self.file).read_text(encoding="utf-8")
            except OSError:
                return None
        lines = text.splitlines()
        if 1 <= self.line <= len(lines):
            return lines[self.line - 1]
        return None

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


class DrumcError(Exception):
    """Root of every error drumc reports to a user (never shown as a traceback)."""

    exit_code = 2

    def __init__(self, message: str, span: Span | None = None, hint: str | None = None):
        super().__init__(message)
        self.message = message
        self.span = span
        self.hint = hint

    def format(self) -> str:
        span = self.span
        head = f"{span}: error: {self.message}" if span else f"error: {self.message}"
        parts = [head]
        line = span.source_line() if span else None
        if span is not None and line is not None:
            width = 1
            if span.end_line == span.line and span.end_column:
                width = max(1, span.end_column - span.column)
            parts.append(f"    {line}")
            parts.append("    " + " " * (span.column - 1) + "^" * width)
        if self.hint:
            parts.append(f"  hint: {self.hint}")
        return "\n".join(parts)

    def __str__(self) -> str:
        return self.format()


class SourceError(DrumcError):
    """Syntax or semantic error in an orchestra or score file."""


class ParameterError(DrumcError, ValueError):
    """A physics or rendering parameter outside its valid range."""


class SafetyError(DrumcError):
    """The compiled stream would violate the arm's safety envelope."""


class ErrorList(DrumcError):
    """Several errors of one file, reported together."""

    def __init__(self, errors: list[DrumcError]):
        if not errors:
            raise ValueError("ErrorList needs at least one error")
        self.errors = list(errors)
        super().__init__(self.errors[0].message, self.errors[0].span)

    def format(self) -> str:
        body = "\n".join(e.format() for e in self.errors)
        n = len(self.errors)
        return f"{body}\n{n} error{'s' if n != 1 else ''}"


E = TypeVar("E", bound=DrumcError)


def did_you_mean(name: str, known: Iterable[str], list_all: bool = False) -> str | None:
    """A hint naming the known names closest to ``name``.

    None when nothing is close, unless ``list_all``: then the hint lists every known name.
    """
    known = list(known)
    close = difflib.get_close_matches(name, known, n=3, cutoff=0.6)
    if close:
        return f"did you mean {' or '.join(repr(c) for c in close)}?"
    return f"known: {', '.join(known)}" if list_all and known else None


def in_source_order(errors: Iterable[E], file: str | None = None) -> list[E]:
    """Errors by position: those without a span first, then ``file``'s own lines,
    then other files' (includes) by file, line and column."""

    def position(error: DrumcError) -> tuple:
        span = error.span
        if span is None:
            return (0, False, "", 0, 0)
        return (1, file is not None and span.file != file, span.file, span.line, span.column)

    return sorted(errors, key=position)


def collected(errors: Sequence[DrumcError]) -> DrumcError:
    """The single error, or an ErrorList of all of them (at least one)."""
    return errors[0] if len(errors) == 1 else ErrorList(list(errors))


def raise_collected(errors: Sequence[DrumcError]) -> None:
    """Raise nothing, the single error, or an ErrorList of all of them."""
    if errors:
        raise collected(errors)
