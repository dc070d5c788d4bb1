"""A set of output files rendered concurrently, then published all or nothing.

``drumc build --watch`` renders the files of one publication set on a small
thread pool: most of a renderer's time is spent where Python lets other
threads run (numpy, hashlib, libsndfile, file writes), so on two cores the
set is in place in about the time of its slowest file rather than the sum.
Each file is written by its own renderer to its own temporary path; nothing
is shared between them but the immutable stream and the (locked) memo.

Worker threads block SIGINT, SIGTERM and SIGHUP: the kernel hands those to
the main thread, where Python handles them anyway, and a C library writing
on a worker (libsndfile, HDF5) never sees a system call cut short by one.
A failure, or Ctrl-C while the set renders, lets the files already being
written finish before their temporaries are removed, so no temporary file
is left behind and no earlier output is touched.
"""

from __future__ import annotations

import concurrent.futures
import os
import signal
from collections.abc import Callable
from pathlib import Path

from .outputs import staged_files

COMPARE_BLOCK = 1 << 20  # bytes read at a time when comparing a new file with the old one
SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))

Write = Callable[[Path], None]  # writes one output file to the temporary path it is given


def _block_signals() -> None:
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)


def pool(workers: int | None = None) -> concurrent.futures.ThreadPoolExecutor:
    """Threads for rendering: one per core, at least two (file I/O overlaps with work)."""
    count = workers or max(2, os.cpu_count() or 1)
    return concurrent.futures.ThreadPoolExecutor(
        count, thread_name_prefix="drumc-render", initializer=_block_signals
    )


def same_bytes(new: Path, old: Path) -> bool:
    """Whether ``old`` exists and holds exactly the bytes of ``new`` (stops at the first
    difference: cheaper than hashing both)."""
    try:
        if old.stat().st_size != new.stat().st_size:
            return False
        with open(new, "rb") as a, open(old, "rb") as b:
            while block := a.read(COMPARE_BLOCK):
                if block != b.read(COMPARE_BLOCK):
                    return False
    except FileNotFoundError:
        return False
    return True


def wait_all(futures: list[concurrent.futures.Future]) -> list:
    """The results of ``futures`` in order, once every one has finished.

    The first failure is raised only after the others are done, so no writer
    is still at work when the caller removes the temporary files.
    """
    try:
        concurrent.futures.wait(futures)
    except BaseException:  # Ctrl-C: let the running writers finish, start no more
        for future in futures:
            future.cancel()
        concurrent.futures.wait(futures)
        raise
    return [future.result() for future in futures]


def write_set(
    executor: concurrent.futures.Executor, folder: Path, jobs: list[tuple[Path, Write]]
) -> tuple[list[Path], list[Path]]:
    """Render ``jobs`` (target, write) concurrently, then rename the changed files into place.

    All or nothing, under the folder lock (:func:`drumc.outputs.staged_files`);
    a file whose new bytes equal the target's is not rewritten.  Jobs start in
    the order given (put the slowest first).  Returns (rewritten, unchanged)
    targets.
    """

    def job(tmp: Path, target: Path, write: Write) -> bool:
        write(tmp)
        return same_bytes(tmp, target)  # compared in the worker too, beside the other files

    same: dict[Path, bool] = {}
    with staged_files(folder, lambda _tmp, target: same[target]) as stage:
        staged = [(stage(target), target, write) for target, write in jobs]
        results = wait_all([executor.submit(job, *entry) for entry in staged])
        same.update(zip([target for _, target, _ in staged], results, strict=True))
    rewritten = [target for target, _ in jobs if not same[target]]
    return rewritten, [target for target, _ in jobs if same[target]]
