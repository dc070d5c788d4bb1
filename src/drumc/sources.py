"""Reading the user's text files, and a guard for the stages that build many objects."""

from __future__ import annotations

import contextlib
import functools
import gc
import json
import re
import stat
import sys
from collections.abc import Iterator
from pathlib import Path

from .errors import DrumcError, SourceError, Span
from .limits import MAX_SOURCE_BYTES

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


def read_text(path: str | Path, what: str) -> str:
    """The text of a user's ``what`` file (score, plan, …), or a DrumcError naming it.

    Only a regular file of at most ``MAX_SOURCE_BYTES`` is read (a link to
    /dev/zero, a FIFO or an 8 GB sparse file is refused before reading);
    UTF-8 with or without a byte-order mark; a byte that is not UTF-8 is
    reported at its line and column.
    """
    path = Path(path)
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):
            raise DrumcError(f"{what} file {str(path)!r} is not a regular file")
        if info.st_size > MAX_SOURCE_BYTES:
            raise DrumcError(_too_big(path, what, info.st_size))
        with open(path, "rb") as handle:
            data = handle.read(MAX_SOURCE_BYTES + 1)  # /proc files report size 0
    except FileNotFoundError:
        raise DrumcError(f"{what} file not found: {str(path)!r}") from None
    except OSError as error:
        raise DrumcError(f"cannot read {what} file {str(path)!r}: {error.strerror}") from None
    if len(data) > MAX_SOURCE_BYTES:
        raise DrumcError(_too_big(path, what, len(data)))
    return decode(data, str(path), what)


def parse_table(text: str, file: str, what: str) -> dict:
    """A TOML file (or JSON, by its suffix) as a dict; errors at their line and column.

    The parsers recurse, so a file nested thousands of levels deep is an error
    here rather than a RecursionError later.
    """
    try:
        data = json.loads(text) if file.lower().endswith(".json") else tomllib.loads(text)
    except json.JSONDecodeError as error:
        raise DrumcError(error.msg, Span(file, error.lineno, error.colno, text=text)) from None
    except tomllib.TOMLDecodeError as error:
        where = re.search(r"\(at line (\d+), column (\d+)\)", str(error))
        span = Span(file, int(where[1]), int(where[2]), text=text) if where else None
        message = re.sub(r"\s*\(at line.*\)$", "", str(error)) or "invalid TOML"
        where_not = "" if span else f"{file}: "  # no line to point at: name the file
        raise DrumcError(f"{where_not}not a valid {what}: {message}", span) from None
    except RecursionError:
        raise DrumcError(f"{what} {file!r} nests too deep to read") from None
    if not isinstance(data, dict):
        raise DrumcError(f"{file}: the {what} must be a table (an object)")
    return data


def decode(data: bytes, file: str, what: str) -> str:
    """UTF-8 text (a leading byte-order mark dropped), or an error at the bad byte."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        start = error.start
        line = data.count(b"\n", 0, start) + 1
        column = start - (data.rfind(b"\n", 0, start) + 1) + 1
        raise SourceError(
            f"{what} file is not UTF-8: byte 0x{data[start]:02x} at line {line}, column {column}",
            Span(file, line, column),
            hint="save the file as UTF-8",
        ) from None


def _too_big(path: Path, what: str, size: int) -> str:
    return (
        f"{what} file {str(path)!r} is {size:,} bytes, more than the "
        f"{MAX_SOURCE_BYTES:,} a drumc source may have"
    )


# Objects made during a pause above which they are frozen: a large score's compile
# (some twenty per note); a small one is left to the collector, which frees its cycles.
FREEZE_ABOVE = 50_000


@contextlib.contextmanager
def gc_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector.

    The language and assembly stages build millions of small acyclic objects;
    repeated full collections over them made large scores superlinear.  When
    the pause built many (``FREEZE_ABOVE``), they are frozen on the way out
    (moved to the collector's permanent generation): they live as long as the
    compile, refcounting frees them, and a collector let loose on them would
    walk each one again as it aged through the three generations (3.5 s of a
    100k-note ``drumc check``).  The price: a cycle made inside is not
    collected until ``gc_release``.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            if gc.get_count()[0] > FREEZE_ABOVE:  # counted while paused, too
                gc.freeze()
            gc.enable()


def gc_release() -> None:
    """Hand what ``gc_paused`` froze back to the collector, and collect once: for a
    process that compiles again and again (``drumc build --watch``), between compiles,
    so that the few cycles of each compile (error tracebacks) do not pile up."""
    gc.unfreeze()
    gc.collect()


def trim_heap() -> bool:
    """Hand the C heap's free pages back to the OS (glibc's ``malloc_trim``); False where
    the C library has none (macOS, musl).  Python and numpy free small blocks into the
    heap, which keeps them resident: after a long build's output, the next output's
    peak would stack on what the last one freed."""
    trim = _malloc_trim()
    if trim is None:
        return False
    trim(0)
    return True


@functools.lru_cache(maxsize=1)
def _malloc_trim():
    try:
        import ctypes

        return ctypes.CDLL(None).malloc_trim  # the process's own C library
    except (OSError, AttributeError):
        return None
