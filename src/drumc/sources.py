"""Reading the user's text files, and a guard for the stages that build many objects."""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator
from pathlib import Path

from .errors import DrumcError


def read_text(path: str | Path, what: str, encoding: str = "utf-8") -> str:
    """The text of a user's ``what`` file (score, plan, …), or a DrumcError naming it."""
    path = Path(path)
    try:
        return path.read_text(encoding=encoding)
    except FileNotFoundError:
        raise DrumcError(f"{what} file not found: {str(path)!r}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise DrumcError(f"cannot read {what} file {str(path)!r}: {error}") from None


@contextlib.contextmanager
def gc_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector.

    The language and assembly stages build millions of small acyclic objects;
    repeated full collections over them made large scores superlinear.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
