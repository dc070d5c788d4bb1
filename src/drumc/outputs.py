"""Atomic file output: write to a temporary file beside the target, then rename.

A failed build therefore never leaves a half-written file or clobbers a
previous good one.  Temporary files are named ``.drumc-PID-NAME.XXXX.SUFFIX``:
one left behind by a process that no longer runs (killed with SIGKILL, or
the machine stopped) is removed the next time drumc writes into that folder.
A build holds an exclusive lock on the output folder itself (flock on the
directory: no lock file is left behind) for its whole publication, so two
builds into one folder cannot mix their files.
"""

from __future__ import annotations

import contextlib
import functools
import os
import re
import secrets
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

from .errors import DrumcError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _publish(tmp: str, target: Path) -> None:
    # mkstemp creates files 0600; give the result the mode a plain open() would.
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, target)


def _kept_alive(target: Path) -> Path | None:
    """A second name (a drumc temporary) for the file at ``target``, if there is one.

    Renaming a new file over an old one frees the old one's blocks inside the rename:
    on the project's machine about 20 ms for a 12 MB file, under the folder lock and
    in front of the next file.  With the old file kept alive by this link the rename
    takes under a millisecond; the link is removed afterwards (``_free_later``).
    """
    if not os.path.isfile(target) or os.path.islink(target):
        return None
    name = target.parent / f"{TEMP_PREFIX}{os.getpid()}-{target.name}.old.{secrets.token_hex(8)}"
    try:
        os.link(target, name)
    except OSError:  # no hard links here (or the name taken): the rename frees the old file
        return None
    return name


_FREEING: list[threading.Thread] = []


def _free_later(old: list[Path]) -> None:
    """Remove the published set's old files on a thread (not a daemon: the process
    waits for it before it exits, and one killed first leaves only drumc temporaries,
    which the next build into the folder removes)."""
    if not old:
        return
    _FREEING[:] = [t for t in _FREEING if t.is_alive()]

    def free() -> None:
        for path in old:
            with contextlib.suppress(OSError):
                os.unlink(path)

    thread = threading.Thread(target=free, name="drumc-free-old-outputs")
    thread.start()
    _FREEING.append(thread)


def wait_freed() -> None:
    """Wait until the old files of every published set are removed: before a command
    reports its files (``drumc build``, each build of a watch)."""
    for thread in list(_FREEING):
        thread.join()


TEMP_PREFIX = ".drumc-"
_STALE = re.compile(rf"^{re.escape(TEMP_PREFIX)}(\d+)-")


def writable_folder(path: str | os.PathLike, what: str = "output folder") -> Path:
    """``path`` if drumc can create or write into it, checked before any work.

    A DrumcError when it is a file, sits below a file, or is not writable.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise DrumcError(f"{what} {str(folder)!r} is a file, not a folder")
    existing = folder
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise DrumcError(f"{what} {str(folder)!r} would sit below the file {str(existing)!r}")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise DrumcError(f"{what} {str(folder)!r}: no permission to write in {str(existing)!r}")
    return folder


def temporary(folder: Path, target: Path) -> str:
    """A new empty temporary file for ``target`` in ``folder`` (stale ones removed first)."""
    remove_stale(folder)
    prefix = f"{TEMP_PREFIX}{os.getpid()}-{target.name}."
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=target.suffix, dir=folder)
    os.close(fd)
    return tmp


def temporary_folder(parent: Path, target: Path) -> Path:
    """A new empty staging folder for ``target`` in ``parent`` (stale ones removed first)."""
    remove_stale(parent)
    return Path(tempfile.mkdtemp(prefix=f"{TEMP_PREFIX}{os.getpid()}-{target.name}.", dir=parent))


@functools.lru_cache(maxsize=64)
def remove_stale(folder: Path) -> int:
    """Remove drumc temporaries (files and staging folders) in ``folder`` whose process
    has ended (once per folder and process)."""
    removed = 0
    with contextlib.suppress(OSError):
        for entry in os.scandir(folder):
            match = _STALE.match(entry.name)
            if not match or _alive(int(match[1])):
                continue
            with contextlib.suppress(OSError):
                if entry.is_dir(follow_symlinks=False):
                    shutil.rmtree(entry.path)
                else:
                    os.unlink(entry.path)
                removed += 1
    return removed


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP while a set of files is renamed into place, so
    a catchable signal stops a build before or after its publication, never inside it
    (and while libsndfile calls back into Python, ``drumc.render.audio``).

    Blocking them in this thread is not enough: the kernel then hands them to any
    thread that does not (numpy's BLAS threads, watchfiles' watcher), and Python
    runs the handler in the main thread all the same.  So the main thread's
    handlers are swapped for one that notes the signal, which is raised again
    once the renames are done.
    """
    held = {getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)}
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread may set handlers; signals are not handled here anyway
        return
    caught: list[int] = []
    # A handler installed outside Python (getsignal: None) could not be put back.
    held = {s for s in held if signal.getsignal(s) is not None}
    previous = {s: signal.signal(s, lambda signum, _frame: caught.append(signum)) for s in held}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        for signum in dict.fromkeys(caught):
            signal.raise_signal(signum)


@contextlib.contextmanager
def folder_lock(folder: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``folder``, or fail at once if another drumc holds it."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock, as before
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise DrumcError(
                f"another drumc build is writing to {str(folder)!r} right now",
                hint="wait for it to finish, or build into another folder",
            ) from None
        yield
    finally:
        os.close(fd)  # closing releases the lock


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary sibling of ``path``; rename it over ``path`` on success."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = None
    try:
        with signals_held():  # a signal between creating it and noting it would leak it
            tmp = temporary(target.parent, target)
        with open(tmp, mode, **kwargs) as handle:
            yield handle
        _publish(tmp, target)
    except BaseException:
        if tmp is not None:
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
    tmp = None
    try:
        with signals_held():
            tmp = temporary(target.parent, target)
        yield Path(tmp)
        _publish(tmp, target)
    except BaseException:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        raise


@contextlib.contextmanager
def staged_files(
    folder: str | os.PathLike, unchanged: Callable[[Path, Path], bool] | None = None
) -> Iterator:
    """All-or-nothing output of several files into ``folder``.

    Yields ``stage(target) -> temporary path``; the caller writes each file to
    its temporary path.  Only when the block succeeds are all of them renamed
    over their targets; on failure every temporary file (and a folder this
    call created) is removed, so earlier outputs stay as they were.
    ``unchanged(tmp, target)``, if given, is asked first for each file: a file
    it says is already there byte for byte is dropped rather than renamed, so
    the target is not rewritten (``drumc build --watch``).
    """
    folder = Path(folder)
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    staged: list[tuple[str, Path]] = []

    def stage(target: str | os.PathLike) -> Path:
        target = Path(target)
        with signals_held():  # created and noted at once: an interruption removes it
            tmp = temporary(folder, target)
            staged.append((tmp, target))
        return Path(tmp)

    with folder_lock(folder):
        try:
            yield stage
            same = [unchanged is not None and unchanged(Path(t), target) for t, target in staged]
            old: list[Path] = []
            with signals_held():
                # In order: a manifest staged last is published last.
                for (tmp, target), keep in zip(staged, same, strict=True):
                    if keep:
                        os.unlink(tmp)
                        continue
                    kept = _kept_alive(target)
                    _publish(tmp, target)
                    if kept is not None:
                        old.append(kept)
                _free_later(old)  # started before a held Ctrl-C is raised again
        except BaseException:
            for tmp, _ in staged:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
            if created:
                with contextlib.suppress(OSError):
                    folder.rmdir()
            raise
