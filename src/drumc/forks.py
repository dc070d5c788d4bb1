"""Independent jobs on every core, in forked children: the cold start of a build.

A short piece's build is mostly fixed costs that do not depend on each other:
simulating the library strokes the cache lacks, importing matplotlib and
drawing the plot, writing the ROS bag.  ``run`` does such jobs in forked
children, at most one per core at a time, so a cold build uses both cores of
the project's machine.  A child inherits the parent's memory (the stream, the
program) copy-on-write, so nothing is pickled on the way in; its return value
comes back pickled through a temporary file (never a pipe: a full pipe would
block the child while the parent waits for it).

Where ``os.fork`` does not exist, or with one core, the jobs run in order in
this process: the same results, only slower.  A job's error is re-raised in
the parent as the error it was when it pickles (every ``DrumcError`` and
``OSError`` does), so the command line reports it exactly as it would have.
"""

from __future__ import annotations

import contextlib
import gc
import os
import pickle
import signal
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

from .errors import DrumcError

POLL_S = 0.002  # how often the parent looks for a finished child


def cores() -> int:
    """How many jobs may run at once: the cores this process may use."""
    if not hasattr(os, "fork"):
        return 1
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def run(jobs: Sequence[Callable[[], Any]], workers: int | None = None) -> list[Any]:
    """Each job's return value, in job order; the first failing job's error is raised."""
    workers = min(len(jobs), workers or cores())
    if workers <= 1:
        return [job() for job in jobs]
    sys.stdout.flush()  # nothing buffered before the fork is written twice
    sys.stderr.flush()
    with tempfile.TemporaryDirectory(prefix="drumc-jobs-") as folder:
        running: dict[int, int] = {}  # pid → job index
        failed: set[int] = set()  # indices of the jobs whose child exited with an error
        try:
            for index in range(len(jobs)):
                if len(running) == workers:
                    _reap(running, failed)
                running[_start(jobs[index], os.path.join(folder, str(index)))] = index
            while running:
                _reap(running, failed)
        finally:
            _stop(running)  # Ctrl-C or SIGTERM here: no child may outlive the build
        return [_result(os.path.join(folder, str(i)), i in failed) for i in range(len(jobs))]


def _stop(running: dict[int, int]) -> None:
    """Terminate and reap the children still running (each unwinds, removing its temporaries)."""
    for pid in running:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGTERM)
    for pid in running:
        with contextlib.suppress(ChildProcessError):
            os.waitpid(pid, 0)
    running.clear()


def _start(job: Callable[[], Any], path: str) -> int:
    pid = os.fork()
    if pid:
        return pid
    status = 1
    # What the child inherited stays alive until it exits: out of the collector's
    # sight, a collection walks only the job's own objects (the plot's full
    # collection took 0.1 s walking the parent's heap).
    gc.freeze()
    signal.signal(signal.SIGTERM, _unwind)  # stopped by the parent: quietly, cleaning up
    try:  # the child: never returns into the parent's code (no finally, no atexit)
        try:
            outcome: tuple[bool, Any] = (True, job())
        except BaseException as error:  # noqa: BLE001  # every error goes back to the parent
            outcome = (False, _portable(error))
        with open(path, "wb") as handle:
            pickle.dump(outcome, handle, protocol=pickle.HIGHEST_PROTOCOL)
        status = 0 if outcome[0] else 1
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)


def _unwind(signum: int, frame) -> None:
    # The parent reports the interruption; a child only unwinds, so that its
    # temporary files are removed on the way out.
    raise SystemExit(128 + signum)


def _portable(error: BaseException) -> BaseException:
    """``error`` if it survives pickling, else a RuntimeError holding its traceback."""
    try:
        pickle.loads(pickle.dumps(error))
        return error
    except Exception:  # noqa: BLE001  # an error whose class cannot be rebuilt
        text = "".join(traceback.format_exception(error))
        return RuntimeError(f"a parallel job failed:\n{text}")


def _reap(running: dict[int, int], failed: set[int]) -> None:
    """Wait until one of our children ends (only ours: os.wait would reap anyone's)."""
    while True:
        for pid, index in list(running.items()):
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                del running[pid]
                if os.waitstatus_to_exitcode(status):
                    failed.add(index)
                return
        time.sleep(POLL_S)


def _result(path: str, failed: bool) -> Any:
    try:
        with open(path, "rb") as handle:
            ok, value = pickle.load(handle)
    except (OSError, EOFError, pickle.UnpicklingError):
        # Killed before it could say why (out of memory, a signal).
        raise DrumcError("a parallel job of this build died without a result") from None
    if not ok:
        raise value
    if failed:
        raise DrumcError("a parallel job of this build exited abnormally")
    return value
