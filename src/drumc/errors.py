"""One error root for everything drumc reports to a user.

Every user-facing error may carry a source span; ``format()`` renders the
``file:line:col: error: message`` header, the source line and a caret, the way
lark's ``UnexpectedInput.get_context`` builds its excerpt on demand.
"""

from __future__ import annotations

import difflib
import functools
import re
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

# Excerpts come only from files of these kinds: an error must never echo a
# file that is not a drumc source (an `include "/etc/passwd"`, say).
SOURCE_SUFFIXES = frozenset({".drum", ".orc", ".toml", ".json", ".csv"})
EXCERPT_WIDTH = 160  # characters of the offending line shown at most
MAX_SHOWN = 100  # distinct errors printed in full; the rest are counted
MAX_MESSAGE = 600  # characters: a message quoting a 100,000-character name is cut
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def printable(text: str) -> str:
    """``text`` with control characters (terminal escapes) shown as \\xNN."""
    return _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text)


def shorten(text: str, width: int = 40) -> str:
    """``text`` cut to ``width`` characters (with "..."), for quoting user input."""
    return text if len(text) <= width else text[: width - 3] + "..."


@functools.lru_cache(maxsize=8)
def _lines(text: str) -> list[str]:
    # Cached: a file with thousands of errors is split once, not once per excerpt.
    return text.splitlines()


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
        """The offending line, if the span is in a drumc source (see SOURCE_SUFFIXES)."""
        if not (self.file.startswith("<") or Path(self.file).suffix in SOURCE_SUFFIXES):
            return None
        text = self.text
        if text is None:
            try:
                text = Path(self.file).read_text(encoding="utf-8-sig")
            except (OSError, UnicodeDecodeError):
                return None
        lines = _lines(text)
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
        message = shorten(self.message, MAX_MESSAGE)
        head = f"{self.span}: error: {message}" if self.span else f"error: {message}"
        parts = [printable(head)]
        line = self.span.source_line() if self.span else None
        if line is not None and self.span is not None:
            parts += _excerpt(line, self.span)
        if self.hint:
            parts.append(printable(f"  hint: {shorten(self.hint, MAX_MESSAGE)}"))
        return "\n".join(parts)

    def __str__(self) -> str:
        return self.format()


def _excerpt(line: str, span: Span) -> list[str]:
    """The line (escaped, cut to EXCERPT_WIDTH around the column) and its caret."""
    width = 1
    if span.end_line == span.line and span.end_column:
        width = max(1, span.end_column - span.column)
    start = max(0, span.column - 1 - EXCERPT_WIDTH // 2)
    cut = line[start : start + EXCERPT_WIDTH]
    before = printable(line[start : span.column - 1])
    marked = printable(line[span.column - 1 : span.column - 1 + width])
    left = "…" if start > 0 else ""
    right = "…" if start + EXCERPT_WIDTH < len(line) else ""
    caret = " " * (len(left) + len(before)) + "^" * max(1, min(len(marked), EXCERPT_WIDTH))
    return [f"    {left}{printable(cut)}{right}", f"    {caret}"]


class SourceWarning(UserWarning):
    """A soft problem at a place in a source file: the build goes on."""


def warn_at(message: str, span: Span | None, hint: str | None = None) -> None:
    """Warn with the error's layout (``file:line:col: message``, the line, a caret)."""
    text = DrumcError(message, span, hint).format().replace(": error: ", ": ", 1)
    warnings.warn(text.removeprefix("error: "), SourceWarning, stacklevel=2)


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
        return "\n".join(summarised(self.errors))


def summarised(errors: list[DrumcError]) -> list[str]:
    """Each distinct error in full, once; repeats counted; at most MAX_SHOWN shown.

    An error repeated at one place (a note inside a repeat, say) is one error
    with "… and N more like it"; linear in the number of errors.
    """
    groups: dict[tuple, list[DrumcError]] = {}
    for error in errors:
        span = error.span
        where = (span.file, span.line, span.column) if span else None
        groups.setdefault((where, error.message), []).append(error)
    out = []
    for i, same in enumerate(groups.values()):
        if i == MAX_SHOWN:
            out.append(f"... and {len(groups) - MAX_SHOWN} more distinct errors not shown")
            break
        out.append(same[0].format())
        if len(same) > 1:
            out.append(f"  ... and {len(same) - 1} more like it at the same place")
    n = len(errors)
    out.append(f"{n} error{'s' if n != 1 else ''}")
    return out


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
