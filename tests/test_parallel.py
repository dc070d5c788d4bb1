"""drumc.parallel: a set of files rendered on threads, published all or nothing."""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

import pytest

from drumc import parallel
from drumc.errors import DrumcError
from drumc.outputs import TEMP_PREFIX, staged_files


@pytest.fixture
def executor():
    with parallel.pool(2) as pool:
        yield pool


def _writes(data: bytes):
    return lambda tmp: tmp.write_bytes(data)


def test_same_bytes(tmp_path: Path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    block = parallel.COMPARE_BLOCK
    a.write_bytes(b"x" * (2 * block + 5))
    b.write_bytes(b"x" * (2 * block + 5))
    assert parallel.same_bytes(a, b)
    b.write_bytes(b"x" * (2 * block + 4) + b"y")  # differs in the last byte of the last block
    assert not parallel.same_bytes(a, b)
    b.write_bytes(b"x" * (2 * block + 6))
    assert not parallel.same_bytes(a, b)
    assert not parallel.same_bytes(a, c)  # no old file


def test_unchanged_files_are_not_rewritten(tmp_path: Path, executor):
    keep, change = tmp_path / "out" / "p.txt", tmp_path / "out" / "p.csv"
    keep.parent.mkdir()
    keep.write_bytes(b"same\n")
    change.write_bytes(b"old\n")
    before = keep.stat()
    jobs = [(keep, _writes(b"same\n")), (change, _writes(b"new\n"))]
    rewritten, unchanged = parallel.write_set(executor, keep.parent, jobs)
    assert (rewritten, unchanged) == ([change], [keep])
    after = keep.stat()
    assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)
    assert change.read_bytes() == b"new\n"
    assert sorted(p.name for p in keep.parent.iterdir()) == ["p.csv", "p.txt"]


def test_a_failure_publishes_nothing_and_leaves_no_temporary(tmp_path: Path, executor):
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "p.txt").write_bytes(b"previous\n")
    slow_started, slow_done = threading.Event(), threading.Event()

    def slow(tmp: Path) -> None:
        slow_started.set()
        threading.Event().wait(0.3)  # still writing when the other job fails
        tmp.write_bytes(b"new\n")
        slow_done.set()

    def fails(tmp: Path) -> None:
        slow_started.wait(30)
        raise DrumcError("the renderer failed")

    jobs = [(folder / "p.csv", fails), (folder / "p.txt", slow)]
    with pytest.raises(DrumcError, match="renderer failed"):
        parallel.write_set(executor, folder, jobs)
    assert slow_done.wait(30)  # a writer still running would leave its temporary now
    assert [p.name for p in folder.iterdir()] == ["p.txt"]
    assert (folder / "p.txt").read_bytes() == b"previous\n"
    assert not any(p.name.startswith(TEMP_PREFIX) for p in folder.iterdir())


def test_jobs_run_at_the_same_time(tmp_path: Path, executor):
    # Each job waits for the other: run one after the other, both would time out.
    meet = threading.Barrier(2, timeout=30)

    def job(tmp: Path) -> None:
        meet.wait()
        tmp.write_bytes(b"ok\n")

    targets = [tmp_path / "a.txt", tmp_path / "b.txt"]
    rewritten, _ = parallel.write_set(executor, tmp_path, [(t, job) for t in targets])
    assert rewritten == targets


@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="POSIX signal masks")
def test_workers_leave_signals_to_the_main_thread(tmp_path: Path, executor):
    masks = []

    def job(tmp: Path) -> None:
        masks.append(signal.pthread_sigmask(signal.SIG_BLOCK, []))
        tmp.write_bytes(b"")

    parallel.write_set(executor, tmp_path, [(tmp_path / "a", job)])
    assert {signal.SIGINT, signal.SIGTERM} <= masks[0]
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])


@pytest.mark.skipif(not hasattr(signal, "pthread_kill"), reason="POSIX threads and signals")
def test_ctrl_c_on_another_thread_waits_for_a_set_being_renamed(tmp_path: Path, monkeypatch):
    # numpy's BLAS and watchfiles run threads, started before any set is renamed,
    # that do not block signals: when the main thread holds SIGINT, the kernel
    # hands a Ctrl-C to one of them, and it must still wait for the renames.
    go, sent = threading.Event(), threading.Event()

    def other_thread() -> None:
        go.wait(30)
        signal.pthread_kill(threading.get_ident(), signal.SIGINT)
        sent.set()

    thread = threading.Thread(target=other_thread)
    thread.start()
    renamed = []
    real_replace = os.replace

    def replace(src, dst):
        if not renamed:  # the first rename: Ctrl-C arrives meanwhile
            go.set()
            sent.wait(30)
        renamed.append(Path(dst).name)
        real_replace(src, dst)

    with pytest.raises(KeyboardInterrupt):
        with staged_files(tmp_path) as stage:
            stage(tmp_path / "a.txt").write_bytes(b"a\n")
            stage(tmp_path / "b.txt").write_bytes(b"b\n")
            monkeypatch.setattr(os, "replace", replace)
    monkeypatch.undo()
    thread.join(30)
    assert renamed == ["a.txt", "b.txt"]
    assert (tmp_path / "b.txt").read_bytes() == b"b\n"


def test_a_published_set_frees_the_old_files_after_the_renames(tmp_path, monkeypatch):
    """The old files are kept alive by a second name while the set is renamed into
    place (their blocks are freed off the renames' path), then removed: afterwards
    the folder holds the new files and nothing else, and a reader that had an old
    file open still reads it whole."""
    from drumc import outputs

    old = {name: os.urandom(200_000) for name in ("a.txt", "b.wav", "c.mat")}
    for name, data in old.items():
        (tmp_path / name).write_bytes(data)
    reader = open(tmp_path / "b.wav", "rb")  # noqa: SIM115  # held across the publish
    freed = []
    real = outputs._free_later
    monkeypatch.setattr(outputs, "_free_later", lambda paths: (freed.extend(paths), real(paths)))
    with staged_files(tmp_path) as stage:
        for name in old:
            stage(tmp_path / name).write_bytes(b"new " + name.encode())
    outputs.wait_freed()
    assert sorted(p.name.split(".old.")[0].rsplit("-", 1)[-1] for p in freed) == sorted(old)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(old)  # no temporaries left
    for name in old:
        assert (tmp_path / name).read_bytes() == b"new " + name.encode()
    assert reader.read() == old["b.wav"]
    reader.close()


def test_where_a_file_cannot_be_linked_it_is_replaced_all_the_same(tmp_path, monkeypatch):
    from drumc import outputs

    (tmp_path / "a.txt").write_text("old")

    def no_links(*args, **kwargs):
        raise OSError("no hard links on this file system")

    monkeypatch.setattr(os, "link", no_links)
    with staged_files(tmp_path) as stage:
        stage(tmp_path / "a.txt").write_text("new")
    outputs.wait_freed()
    assert (tmp_path / "a.txt").read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_a_build_reports_its_files_once_the_old_ones_are_gone(tmp_path, monkeypatch):
    """However slowly the old files go, ``drumc build`` returns (and says what it wrote)
    only when the folder holds its outputs and nothing else."""
    import time

    from drumc.cli import main

    score = tmp_path / "s.drum"
    score.write_text("i 0.5s single\ni 1s single\n")
    args = ["build", str(score), "-o", str(tmp_path / "out"), "--only", "angles,csv,midi"]
    assert main(args) == 0
    real_unlink = os.unlink

    def slow_unlink(path, *a, **k):
        if ".old." in str(path):
            time.sleep(0.3)
        return real_unlink(path, *a, **k)

    monkeypatch.setattr(os, "unlink", slow_unlink)
    score.write_text("i 0.5s single\ni 1.2s single\n")  # every output changes
    assert main(args) == 0
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert names == ["s.angles.txt", "s.csv", "s.mid"], names
