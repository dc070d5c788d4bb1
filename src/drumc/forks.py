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

A job may need a long set-up first (the simulations need scipy: half a
second of imports).  ``standby("module:function")`` forks, at the very start
of a command, a child that runs that function at once, while this process is
still importing drumc and reading the score; ``run(jobs, prepare=function)``
later hands its jobs to that child (which forks its own workers, each
inheriting the set-up) instead of preparing here.  Jobs and results cross as
pickles; without a standby, ``run`` calls ``prepare`` itself, then forks as
usual.
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import itertools
import os
import pickle
import shutil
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


def run(
    jobs: Sequence[Callable[[], Any]],
    workers: int | None = None,
    prepare: Callable[[], None] | None = None,
) -> list[Any]:
    """Each job's return value, in job order; the first failing job's error is raised.

    ``prepare``: what the jobs need done first (imports), done once: by the
    standby started for it, which then runs the (picklable) jobs, else here.
    """
    helper = _STANDBY.get(_name(prepare)) if prepare is not None else None
    if helper is not None and helper.alive:
        return helper.run(jobs) if jobs else helper.dismiss()
    if prepare is not None and jobs:
        prepare()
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


# ---------------------------------------------------------------- standby

_STANDBY: dict[str, Standby] = {}  # "module:function" of a prepare → its child


def _name(function: Callable) -> str:
    return f"{function.__module__}:{function.__qualname__}"


@contextlib.contextmanager
def standby(prepare: str):
    """Within: a child forked now runs ``prepare`` ("module:function", imported there),
    ready for ``run(jobs, prepare=function)``.

    On the way out (done, an error, Ctrl-C) the child is stopped and reaped.
    """
    if cores() < 2:
        yield
        return
    helper = Standby(prepare)
    _STANDBY[prepare] = helper
    try:
        yield
    finally:
        del _STANDBY[prepare]
        helper.close()


class Standby:
    """A forked child that runs ``prepare`` at once, then batches of jobs as they come.

    Each batch crosses as a pickle on a pipe; the child runs it with ``run``
    (forking workers that inherit what ``prepare`` imported), writes the
    pickled outcome to a file and says so on a second pipe.  The child exits
    when told to (SIGTERM) or when the first pipe closes: this process died.
    """

    def __init__(self, prepare: str) -> None:
        self.folder = tempfile.mkdtemp(prefix="drumc-standby-")
        self.batches = 0
        jobs_in, self.jobs_out = os.pipe()
        self.done_in, done_out = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        self.pid = os.fork()
        if not self.pid:
            os.close(self.jobs_out)
            os.close(self.done_in)
            _serve(prepare, jobs_in, done_out, self.folder)
        os.close(jobs_in)
        os.close(done_out)
        self.alive = True

    def run(self, jobs: Sequence[Callable[[], Any]]) -> list[Any]:
        path = os.path.join(self.folder, str(self.batches))
        self.batches += 1
        data = pickle.dumps(list(jobs), protocol=pickle.HIGHEST_PROTOCOL)
        try:
            with open(self.jobs_out, "wb", closefd=False) as pipe:
                pipe.write(len(data).to_bytes(8, "little") + data)
            answered = os.read(self.done_in, 1)
        except BrokenPipeError:
            answered = b""
        if not answered:
            self.close()
        return _result(path, failed=False)

    def dismiss(self) -> list[Any]:
        """Nothing to run after all: the child stops now."""
        self.close()
        return []

    def close(self) -> None:
        """Stop the child, mid-``prepare`` or idle (never mid-batch: ``run`` waits for it)."""
        if self.alive:
            self.alive = False
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGTERM)
            for fd in (self.jobs_out, self.done_in):
                os.close(fd)
            with contextlib.suppress(ChildProcessError):
                os.waitpid(self.pid, 0)
        shutil.rmtree(self.folder, ignore_errors=True)


def _serve(prepare: str, jobs_in: int, done_out: int, folder: str) -> None:
    """The standby child: prepare, then run each batch of jobs that comes; never returns."""
    signal.signal(signal.SIGTERM, _unwind)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to report
    try:
        module, _, function = prepare.partition(":")
        with contextlib.suppress(Exception):  # a failed set-up fails the jobs, more clearly
            getattr(importlib.import_module(module), function)()
        gc.freeze()
        with open(jobs_in, "rb") as pipe:
            for index in itertools.count():
                head = pipe.read(8)
                if len(head) < 8:
                    break
                jobs = pickle.loads(pipe.read(int.from_bytes(head, "little")))
                try:
                    outcome: tuple[bool, Any] = (True, run(jobs))
                except BaseException as error:  # noqa: BLE001  # every error goes back
                    outcome = (False, _portable(error))
                with open(os.path.join(folder, str(index)), "wb") as handle:
                    pickle.dump(outcome, handle, protocol=pickle.HIGHEST_PROTOCOL)
                os.write(done_out, b"1")
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)
