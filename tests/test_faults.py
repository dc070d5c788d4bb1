"""Bad inputs and faults a build must survive: exit 2 (or a clean stop), no traceback,
nothing already on disk changed or left behind, nothing outside the sources echoed."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cli_run import drumc

from drumc.cache import cache_dir, spec_key
from drumc.frontend import rdp_strokes
from drumc.outputs import TEMP_PREFIX, folder_lock, remove_stale

GOOD = 'orchestra "rdp"\ni 0.5s single\ni +0.3s gravity_mf\n'


def clean(run) -> None:
    assert run.returncode == 2, run.stderr
    assert "Traceback" not in run.stderr


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def long_score(folder: Path, minutes: int = 20) -> Path:
    path = folder / "long.drum"
    path.write_text(
        f'orchestra "rdp"\nrepeat {minutes * 10} 0.5s every=6s {{\n  i 0 gravity_mf\n}}\n'
    )
    return path


# ---------------------------------------------------------------- inputs


@pytest.mark.parametrize("kind", ["fifo", "devzero", "folder", "sparse"])
def test_a_score_that_is_not_a_plain_text_file_is_refused_before_reading(tmp_path, kind):
    path = tmp_path / "piece.drum"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "devzero":
        path.symlink_to("/dev/zero")
    elif kind == "folder":
        path.mkdir()
    else:
        with open(path, "wb") as handle:
            handle.truncate(8 * 1024**3)  # 8 GB, sparse
    run = drumc("check", path, timeout=30)
    clean(run)
    assert "not a regular file" in run.stderr or "more than the" in run.stderr


def test_a_byte_order_mark_is_accepted_in_scores_orchestras_and_plans(tmp_path):
    (tmp_path / "kit.orc").write_bytes(b"\xef\xbb\xbf" + b'include "rdp"\n')
    (tmp_path / "piece.drum").write_bytes(b"\xef\xbb\xbf" + b'orchestra "kit"\ni 0.5s single\n')
    assert drumc("check", tmp_path / "piece.drum").returncode == 0


def test_a_byte_that_is_not_utf8_is_reported_at_its_line_and_column(tmp_path):
    (tmp_path / "piece.drum").write_bytes(b'orchestra "rdp"\ni 0.5s sin\xffgle\n')
    run = drumc("check", tmp_path / "piece.drum")
    clean(run)
    assert "piece.drum:2:11: error:" in run.stderr and "byte 0xff" in run.stderr


# ---------------------------------------------------------------- nothing echoed


def test_an_include_never_quotes_a_file_that_is_not_an_orchestra(tmp_path):
    secret = "DRUMC_CANARY_7f3a"
    for target in ("/proc/self/environ", "/etc/passwd"):
        (tmp_path / "kit.orc").write_text(f'include "{target}"\n')
        (tmp_path / "piece.drum").write_text('orchestra "kit"\ni 0.5s single\n')
        run = drumc("check", tmp_path / "piece.drum", env={**os.environ, "CANARY": secret})
        clean(run)
        assert secret not in run.stderr and "root:" not in run.stderr
        assert "cannot find orchestra file" in run.stderr


def test_terminal_escapes_in_a_bad_line_are_printed_escaped(tmp_path):
    (tmp_path / "piece.drum").write_text('orchestra "rdp"\ni 0.5s \x1b[2J\x1b]0;pwned\x07single\n')
    run = drumc("check", tmp_path / "piece.drum")
    clean(run)
    assert "\x1b" not in run.stderr and "\x07" not in run.stderr
    assert "\\x1b[2J" in run.stderr


def test_a_very_long_bad_line_is_cut(tmp_path):
    (tmp_path / "piece.drum").write_text('orchestra "rdp"\ni 0.5s ' + "x" * 100_000 + "\n")
    run = drumc("check", tmp_path / "piece.drum")
    clean(run)
    assert len(run.stderr) < 2_000


def test_one_error_repeated_in_a_repeat_is_printed_once(tmp_path):
    (tmp_path / "piece.drum").write_text(
        'orchestra "rdp"\nrepeat 100000 0s every=1s {\n  i 0 single range=head..5rad\n}\n'
    )
    run = drumc("check", tmp_path / "piece.drum", timeout=300)
    clean(run)
    assert len(run.stderr) < 5_000, run.stderr[:500]
    assert "more like it" in run.stderr or run.stderr.count("error:") < 5


# ---------------------------------------------------------------- output paths


@pytest.mark.parametrize(
    "command", [["build", "{score}"], ["stroke", "single"], ["plot", "{score}"]]
)
def test_an_output_folder_that_is_a_file_is_an_error_before_any_work(tmp_path, command):
    (tmp_path / "piece.drum").write_text(GOOD)
    blocker = tmp_path / "file"
    blocker.write_text("keep me")
    args = [a.format(score=tmp_path / "piece.drum") for a in command]
    for out in (blocker, blocker / "below"):
        target = out / "x.png" if command[0] == "plot" else out
        run = drumc(*args, "-o", target)
        clean(run)
        assert "is a file" in run.stderr or "below the file" in run.stderr
    assert blocker.read_text() == "keep me"


def test_a_full_disk_is_a_clear_error_and_leaves_nothing_behind(tmp_path):
    mount = tmp_path / "small"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)])
    if done.returncode != 0:
        pytest.skip("cannot mount a small filesystem here")
    try:
        (tmp_path / "piece.drum").write_text(GOOD)
        run = drumc("build", tmp_path / "piece.drum", "-o", mount)
        clean(run)
        assert "No space left on device" in run.stderr or "bytes free" in run.stderr
        assert list(mount.iterdir()) == []
    finally:
        subprocess.run(["umount", str(mount)])


# ---------------------------------------------------------------- signals, locks


def _wait_for_temporaries(folder: Path, process, limit_s: float = 60) -> bool:
    end = time.monotonic() + limit_s
    while time.monotonic() < end and process.poll() is None:
        if any(p.name.startswith(TEMP_PREFIX) for p in folder.iterdir()):
            return True
        time.sleep(0.005)
    return False


def _start_build(score: Path, out: Path):
    return subprocess.Popen(
        [sys.executable, "-m", "drumc.cli", "build", str(score), "-o", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_sigterm_during_the_write_leaves_the_old_outputs_and_no_temporaries(tmp_path):
    out = tmp_path / "out"
    score = long_score(tmp_path)
    assert drumc("build", score, "-o", out, "--only", "angles,onsets").returncode == 0
    before = snapshot(out)
    process = _start_build(score, out)
    if not _wait_for_temporaries(out, process):
        process.kill()
        pytest.skip("the build finished before it could be interrupted")
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert "Traceback" not in err and not any(p.name.startswith(TEMP_PREFIX) for p in out.iterdir())
    if process.returncode == 0:  # the signal came after the publication: a whole new set
        assert snapshot(out).keys() > before.keys()
        return
    assert process.returncode == 128 + signal.SIGTERM
    assert snapshot(out) == before


def test_temporaries_of_a_killed_build_are_removed_by_the_next_build(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    score = long_score(tmp_path)
    process = _start_build(score, out)
    if not _wait_for_temporaries(out, process):
        process.kill()
        pytest.skip("the build finished before it could be killed")
    process.kill()
    process.wait()
    assert any(p.name.startswith(TEMP_PREFIX) for p in out.iterdir())
    (tmp_path / "piece.drum").write_text(GOOD)
    assert drumc("build", tmp_path / "piece.drum", "-o", out, "--only", "angles").returncode == 0
    assert not any(p.name.startswith(TEMP_PREFIX) for p in out.iterdir())


def test_a_second_build_into_a_locked_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "piece.angles.txt").write_text("old\n")
    (tmp_path / "piece.drum").write_text(GOOD)
    with folder_lock(out):  # as a build in progress holds it
        run = drumc("build", tmp_path / "piece.drum", "-o", out)
    clean(run)
    assert "another drumc build is writing" in run.stderr
    assert (out / "piece.angles.txt").read_text() == "old\n"


# ---------------------------------------------------------------- the cache


@pytest.mark.parametrize("damage", ["fifo", "folder", "garbage", "empty"])
def test_a_damaged_cache_entry_is_rebuilt_never_read(tmp_path, damage, monkeypatch):
    monkeypatch.setenv("DRUMC_CACHE_DIR", str(tmp_path / "cache"))
    (tmp_path / "piece.drum").write_text(GOOD)
    assert drumc("check", tmp_path / "piece.drum").returncode == 0
    entry = cache_dir() / f"{spec_key(rdp_strokes()['single'])}.npz"
    assert entry.is_file()
    entry.unlink()
    shutil.rmtree(cache_dir() / "compile")  # else the check reuses its compile, reading no stroke
    if damage == "fifo":
        os.mkfifo(entry)
    elif damage == "folder":
        entry.mkdir()
        (entry / "x").write_text("x")
    else:
        entry.write_bytes(b"not a zip" if damage == "garbage" else b"")
    run = drumc("check", tmp_path / "piece.drum", timeout=60)
    assert run.returncode == 0, run.stderr
    assert entry.is_file()
    with np.load(entry) as data:
        assert len(data["angles"]) == 454


# ---------------------------------------------------------------- listening-test tables


def test_listening_test_tables_survive_huge_cells_odd_digits_and_open_quotes(tmp_path):
    key = tmp_path / "key.csv"
    key.write_text(
        "participant,trial,human,stroke_type\n" + "".join(f"p1,{t},A,single\n" for t in range(1, 5))
    )
    header = "participant,trial,answer,confidence,similarity\n"
    cases = {
        "huge.csv": header + "p1,1,A,3," + "9" * 200_000 + "\n",
        "super.csv": header + "p1,1,A,\u00b2,3\n",
        "quote.csv": header + 'p1,1,A,3,3\np1,2,"B,3,3\np1,3,A,3,3\np1,4,A,3,3\n',
    }
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        run = drumc("listen-test", "analyze", tmp_path / name, "--key", key)
        clean(run)
        assert f"{name}:" in run.stderr
        if name == "quote.csv":
            assert f"{name}:3:" in run.stderr  # where the unclosed quote opens


def _dead_pid() -> int:
    pid = 4_000_000
    while True:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return pid
        except PermissionError:
            pass
        pid += 1


def test_stale_temporaries_and_staging_folders_of_dead_processes_are_removed(tmp_path):
    dead, alive = _dead_pid(), os.getppid()
    stale_file = tmp_path / f"{TEMP_PREFIX}{dead}-piece.wav.x1.wav"
    stale_folder = tmp_path / f"{TEMP_PREFIX}{dead}-export.x2"
    live_file = tmp_path / f"{TEMP_PREFIX}{alive}-piece.mid.x3.mid"
    other = tmp_path / ".piece.wav.tmp"  # not drumc's naming: never touched
    stale_file.write_text("x")
    stale_folder.mkdir()
    (stale_folder / "p1").mkdir()
    live_file.write_text("x")
    other.write_text("x")
    remove_stale.cache_clear()
    assert remove_stale(tmp_path) == 2
    assert not stale_file.exists() and not stale_folder.exists()
    assert live_file.exists() and other.exists()
