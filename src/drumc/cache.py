"""On-disk cache of simulated strokes.

Key: sha256 of the engine version, a fingerprint of the engine's source
files and ``repr(spec)`` (specs are frozen dataclasses whose repr spells
every parameter, floats exactly).  The fingerprint means an edited engine
never trusts entries of another build, even if nobody bumped the version.  Location:
``$DRUMC_CACHE_DIR``, else the platform's user cache folder for "drumc".
Entries are ``.npz`` files written to a temporary file and renamed into place,
so a concurrent reader sees either nothing or a whole file.  An entry is
trusted only if it loads, names the same key, has the shapes the spec implies
and matches its stored checksum; anything else is rebuilt.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import shutil
import stat
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import platformdirs

from .outputs import atomic_write
from .physics import engine
from .physics.engine import ENGINE_VERSION
from .physics.spec import StrokeResult, StrokeSpec

_ARRAYS = ("angles", "impact_times", "impact_speeds", "grip")
_PHYSICS = Path(engine.__file__).resolve().parent


def cache_dir() -> Path:
    """The folder holding cached strokes (not created here)."""
    return Path(os.environ.get("DRUMC_CACHE_DIR") or platformdirs.user_cache_dir("drumc"))


def sources_digest(folder: Path, pattern: str, prefix: bytes = b"") -> str:
    """Hex sha256 of ``prefix`` and of each file ``folder.glob(pattern)`` finds, by its
    path within ``folder`` and its bytes: what code a cache entry was made by."""
    digest = hashlib.sha256(prefix)
    for path in sorted(folder.glob(pattern)):
        digest.update(str(path.relative_to(folder)).encode("utf-8") + b"\0" + path.read_bytes())
    return digest.hexdigest()


@functools.lru_cache(maxsize=1)
def engine_fingerprint() -> str:
    """Hex sha256 of the physics package's source files (read once per process)."""
    return sources_digest(_PHYSICS, "*.py")


def json_entry(kind: str, key: str) -> Path:
    """The file of a small JSON entry of ``kind`` (a folder of the cache) named by ``key``,
    a text spelling everything the entry depends on."""
    return cache_dir() / kind / (hashlib.sha256(key.encode("utf-8")).hexdigest() + ".json")


def load_json(kind: str, key: str) -> Any:
    """The data stored under ``key``, or None if there is none or it is not JSON (the
    caller checks its fields)."""
    try:
        with open(json_entry(kind, key), encoding="utf-8") as handle:
            return json.load(handle)
    except (OSError, ValueError):
        return None


def store_json(kind: str, key: str, data: Any) -> None:
    """Store ``data`` under ``key`` atomically; an unwritable cache is only slower."""
    try:
        with atomic_write(json_entry(kind, key), "w", encoding="utf-8") as handle:
            json.dump(data, handle)
    except OSError:
        return


def owner_only(path: Path) -> bool:
    """Whether a pickle (code, when loaded) may be read from or written to ``path``: its
    folder is this user's and writable by nobody else, and so is ``path`` if it exists
    (and is no symlink).  Never on a system without owners (Windows)."""
    if not hasattr(os, "getuid"):
        return False

    def private(st: os.stat_result) -> bool:
        return st.st_uid == os.getuid() and not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)

    try:
        folder = path.parent.lstat()
        if not (stat.S_ISDIR(folder.st_mode) and private(folder)):
            return False
        own = path.lstat()
    except FileNotFoundError:
        return True  # the folder is private and the file not there yet
    except OSError:
        return False
    return private(own) and not stat.S_ISLNK(own.st_mode)


def spec_key(spec: StrokeSpec) -> str:
    """Hex sha256 naming ``spec`` simulated by this engine build."""
    text = f"drumc-engine {ENGINE_VERSION} {engine_fingerprint()}\n{spec!r}"
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _entry(key: str) -> Path:
    return cache_dir() / f"{key}.npz"


def _checksum(arrays: dict[str, np.ndarray], floor: float, rate: int, info: str) -> str:
    digest = hashlib.sha256()
    for name in _ARRAYS:
        digest.update(np.ascontiguousarray(arrays[name], dtype=np.float64).tobytes())
    digest.update(repr((float(floor), int(rate), info)).encode("utf-8"))
    return digest.hexdigest()


def load(spec: StrokeSpec) -> StrokeResult | None:
    """The cached result for ``spec``, or None when missing, corrupt or stale."""
    key = spec_key(spec)
    entry = _entry(key)
    if not _regular(entry):
        _discard(entry)  # a folder, FIFO or device named like an entry: never read it
        return None
    try:
        with np.load(entry, allow_pickle=False) as data:
            stored = {name: data[name] for name in data.files}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None
    return _validated(spec, key, stored)


def _regular(path: Path) -> bool:
    try:
        return stat.S_ISREG(path.lstat().st_mode)
    except OSError:
        return False


def _discard(path: Path) -> None:
    """Remove whatever non-file sits at an entry's name, so the entry can be rebuilt."""
    with contextlib.suppress(OSError):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()


def _validated(spec: StrokeSpec, key: str, stored: dict) -> StrokeResult | None:
    try:
        arrays = {name: stored[name] for name in _ARRAYS}
        floor, rate = float(stored["floor"]), int(stored["rate"])
        info, checksum = str(stored["info"]), str(stored["checksum"])
        ok = str(stored["key"]) == key
    except (KeyError, ValueError, TypeError):
        return None
    n = spec.length_samples
    ok = ok and all(a.ndim == 1 and a.dtype == np.float64 for a in arrays.values())
    ok = ok and len(arrays["angles"]) == n and len(arrays["grip"]) == n
    ok = ok and len(arrays["impact_times"]) == len(arrays["impact_speeds"])
    ok = ok and rate == spec.rate and checksum == _checksum(arrays, floor, rate, info)
    if not ok:
        return None
    return StrokeResult(spec=spec, floor=floor, rate=rate, info=json.loads(info), **arrays)


def store(result: StrokeResult) -> None:
    """Write ``result`` atomically; an unwritable cache folder is skipped silently."""
    key = spec_key(result.spec)
    arrays = {name: np.asarray(getattr(result, name), dtype=np.float64) for name in _ARRAYS}
    info = json.dumps(result.info, sort_keys=True)
    checksum = _checksum(arrays, result.floor, result.rate, info)
    try:
        with atomic_write(_entry(key), "wb") as handle:
            np.savez(
                handle,
                key=key,
                floor=result.floor,
                rate=result.rate,
                info=info,
                checksum=checksum,
                **arrays,  # type: ignore[arg-type]  # numpy's stub matches **kwds to allow_pickle
            )
    except OSError:
        return
