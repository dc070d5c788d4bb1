"""Atomic file output: write to a temporary file beside the target, then rename.

A failed build therefore never leaves a half-written file or clobbers a
previous good one.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _publish(tmp: str, target: Path) -> None:
    # mkstemp creates files 0600; give the result the mode a plain open() would.
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, target)


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary sibling of ``path``; rename it over ``path`` on success."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, mode, **kwargs) as handle:
            yield handle
        _publish(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def open_binary(target: str | os.PathLike | IO[bytes]) -> contextlib.AbstractContextManager:
    """``atomic_write(target, "wb")`` for a path; an open binary file is used as it is."""
    if isinstance(target, (str, os.PathLike)):
        return atomic_write(target, "wb")
    return contextlib.nullcontext(target)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path for libraries that want a file name (soundfile, savemat)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        _publish(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def staged_files(folder: str | os.PathLike) -> Iterator:
    """All-or-nothing output of several files into ``folder``.

    Yields ``stage(target) -> temporary path``; the caller writes each file to
    its temporary path.  Only when the block succeeds are all of them renamed
    over their targets; on failure every temporary file (and a folder this
    call created) is removed, so earlier outputs stay as they were.
    """
    folder = Path(folder)
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    staged: list[tuple[str, Path]] = []

    def stage(target: str | os.PathLike) -> Path:
        target = Path(target)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=folder)
        os.close(fd)
        staged.append((tmp, target))
        return Path(tmp)

    try:
        yield stage
    except BaseException:
        for tmp, _ in staged:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        if created:
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise
    for tmp, target in staged:
        _publish(tmp, target)
