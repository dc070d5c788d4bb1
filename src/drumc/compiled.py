"""On-disk cache of whole compiles: a build after a check or an import of the same score
reuses their realize → assemble → verify.

The score is loaded as always (parse, resolve, place, solve: warnings are
printed again, an orchestra newly put next to the score is found), and the
loaded :class:`~drumc.program.Program` is the key: sha256 of its pickle (every
note, its solved stroke, the kit, the controllers, the tempo map, the source
paths: all that the later stages read), of drumc's own source files (an edited
compiler never trusts another build's entry) and of the Python and numpy
versions.  An entry is the pickled compile with a sha256 of its bytes.

A pickle is code, so an entry is read only if it is a regular file owned by
this user, in a folder owned by this user, neither writable by anyone else
(``drumc.cache.owner_only``): a shared ``DRUMC_CACHE_DIR`` is never trusted
with a compile.  An entry whose digest does not match, or whose pickle fails
to load, is a miss and is removed.

An entry is kept only where reading it back pays: a score of at most
``MAX_NOTES`` notes and ``MAX_SAMPLES`` samples an arm (keying a program
costs about 10 µs a note, a long stream's pickle fills the disk), and a
compile that took at least twice as long as pickling it (loading takes about
as long as the pickling: a 10,000-note single-stick score compiles from its
strokes in 0.2 s and would load in 0.4 s; the 3,040-hit kit groove of
``bench/import.py`` compiles in 1.0–1.4 s and loads in 0.2 s).  At most
``MAX_ENTRIES`` entries are kept, the least recently used go first.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import pickle
import stat
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from .cache import cache_dir, owner_only, sources_digest
from .outputs import atomic_write

if TYPE_CHECKING:
    from .program import Program

FORMAT = b"drumc-compile 1\n"
MAX_NOTES = 5_000
MAX_SAMPLES = 600_000  # per arm: 10 minutes at 1 kHz, as drumc.render.publish
MAX_ENTRIES = 16

T = TypeVar("T")


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """Hex sha256 of drumc's Python sources and the versions the compile depends on."""
    versions = f"{sys.version} numpy {np.__version__}".encode()
    return sources_digest(Path(__file__).resolve().parent, "**/*.py", versions)


def key_of(program: Program) -> str | None:
    """The entry's key for ``program``; None where a compile of it is not cached."""
    if len(program.notes) > MAX_NOTES:
        return None
    try:
        data = pickle.dumps(program, protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, TypeError, AttributeError):
        return None
    return hashlib.sha256(FORMAT + code_fingerprint().encode() + data).hexdigest()


def folder() -> Path:
    return cache_dir() / "compile"


def compile_cached(program: Program, compile_program: Callable[[Program], T]) -> T:
    """``compile_program(program)``, or the stored compile of the same program."""
    key = key_of(program)
    if key is None:
        return compile_program(program)
    found = load(key)
    if found is not None:
        return found
    start = time.perf_counter()
    result = compile_program(program)
    if _short(result):
        store(key, result, time.perf_counter() - start)
    return result


def _short(result) -> bool:
    arms = getattr(result, "arms", None) or {"": result}
    return all(arm.stream.length <= MAX_SAMPLES for arm in arms.values())


def load(key: str):
    """The compile stored under ``key``, or None (missing, untrusted or damaged)."""
    path = folder() / f"{key}.pickle"
    try:
        regular = stat.S_ISREG(path.lstat().st_mode)
    except OSError:
        return None
    if not (regular and owner_only(path)):
        return None
    try:
        blob = path.read_bytes()
    except OSError:
        return None
    n = len(FORMAT)
    head, digest, payload = blob[:n], blob[n : n + 64], blob[n + 65 :]
    try:
        ok = head == FORMAT and digest == hashlib.sha256(payload).hexdigest().encode()
        result = pickle.loads(payload) if ok else None
    except Exception:  # noqa: BLE001  # any damaged entry is only a miss
        result = None
    if result is None:
        with contextlib.suppress(OSError):
            path.unlink()
        return None
    with contextlib.suppress(OSError):
        os.utime(path)  # recently used: pruned last
    return result


def store(key: str, result, compile_seconds: float) -> None:
    """Write the entry atomically, unless loading it would take about as long as the
    compile took (``compile_seconds``); an unwritable cache is only slower."""
    start = time.perf_counter()
    try:
        payload = pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, TypeError, AttributeError):
        return
    if 2 * (time.perf_counter() - start) > compile_seconds:
        return  # reading it back would not pay
    digest = hashlib.sha256(payload).hexdigest().encode()
    try:
        folder().mkdir(parents=True, exist_ok=True, mode=0o700)
        with atomic_write(folder() / f"{key}.pickle", "wb") as handle:
            handle.write(FORMAT + digest + b"\n")
            handle.write(payload)
        _prune()
    except OSError:
        return


def _prune() -> None:
    entries = []
    for path in folder().glob("*.pickle"):
        with contextlib.suppress(OSError):
            entries.append((path.stat().st_mtime, path))
    for _, path in sorted(entries, reverse=True)[MAX_ENTRIES:]:
        with contextlib.suppress(OSError):
            path.unlink()
