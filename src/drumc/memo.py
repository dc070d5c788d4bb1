"""Results a long-lived process keeps between builds (``drumc build --watch``).

One-shot commands never set :data:`ACTIVE`, and every stage then works as it
always did.  A watch session installs a :class:`Memo`; the stages that
consult it (orchestra loading, realize, the text formatter, the audio
renderer, the manifest's file hashes) look results up by a key made of
everything the result depends on (the bytes of a file, a stroke spec, the
values of a block of samples), so a hit returns exactly what a fresh
computation would: the outputs stay byte-identical to a cold build.

Entries live for two generations: what the last successful build used is
kept, everything older is dropped, so memory follows the piece being
edited rather than the history of edits.
"""

from __future__ import annotations

import hashlib
import os
import threading
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

T = TypeVar("T")


class Memo:
    """A two-generation cache: ``get(key, make)``; ``advance()`` after a successful build."""

    def __init__(self) -> None:
        self._current: dict[Hashable, Any] = {}
        self._previous: dict[Hashable, Any] = {}
        self.hits = 0
        self.misses = 0
        self._lock = threading.Lock()
        # Formatted text and rendered audio blocks take about as much memory as the
        # files; the session turns them off for pieces too long to keep (watch.py).
        self.blocks = True

    def get(self, key: Hashable, make: Callable[[], T]) -> T:
        # Renderers run on several threads (drumc.parallel): the lock guards the
        # dicts, never ``make`` (two threads may make one value; both are equal).
        with self._lock:
            if key in self._current:
                self.hits += 1
                return self._current[key]
            found = key in self._previous
            if found:
                self.hits += 1
                value = self._previous.pop(key)
            else:
                self.misses += 1
        if not found:
            value = make()
        with self._lock:
            self._current[key] = value
        return value

    def holds(self, key: Hashable) -> bool:
        """Whether ``get(key, …)`` would find a value (nothing is counted or moved)."""
        with self._lock:
            return key in self._current or key in self._previous

    def put(self, key: Hashable, value: Any) -> None:
        with self._lock:
            self._previous.pop(key, None)
            self._current[key] = value

    def advance(self) -> None:
        """Start a new generation: entries the last build did not use are dropped."""
        self._previous, self._current = self._current, {}
        self.hits = self.misses = 0

    def __len__(self) -> int:
        return len(self._current) + len(self._previous)


ACTIVE: Memo | None = None  # the watch session's memo; None in one-shot commands


def blocks() -> Memo | None:
    """The active memo if it keeps output blocks (formatted text, audio), else None."""
    return ACTIVE if ACTIVE is not None and ACTIVE.blocks else None


def digest(*parts: bytes | str | int | float | None) -> bytes:
    """A 32-byte sha256 key of ``parts`` (byte strings and small scalars).

    sha256, not blake2b: OpenSSL runs it on the CPU's SHA instructions (x86
    SHA-NI, ARMv8), twice as fast as blake2b where they exist, and a watch
    session hashes every text block of every build (about 17 MB for Alive).
    """
    h = hashlib.sha256()
    for part in parts:
        data = part if isinstance(part, bytes) else repr(part).encode()
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.digest()


def _file_key(path: str | os.PathLike) -> tuple:
    info = os.stat(path)
    return ("sha256", os.path.abspath(path), info.st_ino, info.st_size, info.st_mtime_ns)


def file_sha256(path: str | os.PathLike, compute: Callable[[str | os.PathLike], str]) -> str:
    """``compute(path)`` (a hex sha256), memoized by the file's path, inode, size and mtime.

    The path is part of the key, so an inode reused by another file of the same
    size (a staged file's, renamed away) cannot answer for it.
    """
    if ACTIVE is None:
        return compute(path)
    return ACTIVE.get(_file_key(path), lambda: compute(path))
