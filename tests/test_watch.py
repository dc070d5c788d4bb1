"""`drumc build --watch`: a real watch session in a subprocess, driven by editing its files.

Every rebuild is checked against a cold `drumc build` of the same files into
another folder: byte-identical outputs.  Unchanged outputs must not be
rewritten (same inode and mtime), an edit with errors must leave the previous
outputs as they were and print file:line:col, and Ctrl-C must leave every
file whole and no temporary behind.
"""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from cli_run import drumc

pytest.importorskip("watchfiles")

ORCHESTRA = 'include "rdp"\nstroke mine from=single theta0=0.3rad\n'
SCORE = 'orchestra "mine"\ni 0.5s   single\ni 2s     mine\ni 4s     gravity_p\n'
TIMEOUT = 120  # s to wait for any one line of the session (cold simulation included)


class Session:
    """``drumc build piece.drum -o out --watch`` in ``folder``, its stderr read by a thread."""

    def __init__(self, folder: Path, *extra: str):
        self.process = subprocess.Popen(
            [sys.executable, "-m", "drumc.cli", "build", "piece.drum", "-o", "out", "--watch"]
            + list(extra),
            cwd=folder,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.stderr: list[str] = []
        self.stdout: list[str] = []
        # Both pipes are drained all along, so the session never blocks on a full one.
        self.readers = [
            threading.Thread(target=self._read, args=(self.process.stderr, True), daemon=True),
            threading.Thread(target=self._read, args=(self.process.stdout, False), daemon=True),
        ]
        for reader in self.readers:
            reader.start()

    def _read(self, pipe, is_stderr: bool) -> None:
        for line in pipe:
            (self.stderr if is_stderr else self.stdout).append(line)
            if is_stderr:
                self.lines.put(line)

    def wait_for(self, text: str) -> list[str]:
        """Lines up to and including the first one containing ``text``."""
        seen = []
        deadline = time.monotonic() + TIMEOUT
        while True:
            try:
                line = self.lines.get(timeout=max(0.1, deadline - time.monotonic()))
            except queue.Empty:
                self.process.kill()
                raise AssertionError(f"no {text!r} in {''.join(self.stderr)}") from None
            seen.append(line)
            if text in line:
                return seen

    def finish(self) -> tuple[int, str]:
        code = self.process.wait(timeout=TIMEOUT)
        for reader in self.readers:
            reader.join(timeout=TIMEOUT)
        return code, "".join(self.stdout)


def files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def identities(folder: Path) -> dict[str, tuple[int, int]]:
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in folder.iterdir()}


def cold(folder: Path, into: str) -> dict[str, bytes]:
    """The outputs a cold `drumc build` of the files as they are now writes."""
    result = drumc("build", "piece.drum", "-o", into, cwd=folder)
    assert result.returncode == 0, result.stderr
    return files(folder / into)


def save(path: Path, text: str) -> None:
    """Write ``text`` as an editor does: a new file renamed over the old one."""
    tmp = path.with_name(path.name + ".swp~")
    tmp.write_text(text)
    os.replace(tmp, path)


@pytest.fixture
def piece(tmp_path: Path) -> Path:
    (tmp_path / "mine.orc").write_text(ORCHESTRA)
    (tmp_path / "piece.drum").write_text(SCORE)
    return tmp_path


def test_edits_rebuild_exactly_what_a_cold_build_writes(piece: Path):
    session = Session(piece, "--max-rebuilds", "4")
    session.wait_for("watching")
    first = files(piece / "out")
    assert first == cold(piece, "cold0")
    assert len(first) == 12  # every output (the notation too), the manifest included

    # 1. One note's stroke changes.
    save(piece / "piece.drum", SCORE.replace("i 4s     gravity_p", "i 4s     gravity_f"))
    session.wait_for("built in")
    after_note = files(piece / "out")
    assert after_note == cold(piece, "cold1")
    assert after_note["piece.angles.txt"] != first["piece.angles.txt"]

    # 2. The orchestra changes the stroke `mine` (the score is untouched).
    (piece / "mine.orc").write_text(ORCHESTRA.replace("0.3rad", "0.25rad"))
    session.wait_for("built in")
    after_orc = files(piece / "out")
    assert after_orc == cold(piece, "cold2")
    assert after_orc["piece.angles.txt"] != after_note["piece.angles.txt"]

    # 3. A comment at a line's end: only the manifest (the score's sha256) changes,
    # and no other file is rewritten.
    before = identities(piece / "out")
    text = (piece / "piece.drum").read_text().replace("single\n", "single  ; a comment\n")
    save(piece / "piece.drum", text)
    built = session.wait_for("built in")
    assert "1 written, 11 unchanged" in built[-1]
    now = identities(piece / "out")
    assert now.pop("piece.manifest.json") != before.pop("piece.manifest.json")
    assert now == before
    good = cold(piece, "cold3")
    assert files(piece / "out") == good
    before = identities(piece / "out")

    # 4. An error: reported at file:line:col, the previous outputs stay as they were.
    save(piece / "piece.drum", text.replace("gravity_f", "gravty_f"))
    lines = session.wait_for("error")
    assert any("piece.drum:4:" in line and "gravty_f" in line for line in lines)
    code, stdout = session.finish()
    assert code == 2  # the status of the last build
    assert identities(piece / "out") == before
    assert files(piece / "out") == good
    assert stdout.count("safety: ok") == 4  # the first build and three rebuilds
    assert not [p for p in (piece / "out").iterdir() if p.name.startswith(".drumc-")]


def test_a_save_with_errors_then_a_fix(piece: Path):
    session = Session(piece, "--max-rebuilds", "2")
    session.wait_for("watching")
    good = files(piece / "out")
    save(piece / "piece.drum", SCORE.replace("i 2s ", "i 2s x"))
    session.wait_for("error")
    assert files(piece / "out") == good
    save(piece / "piece.drum", SCORE.replace("i 0.5s", "i 0.25s"))
    session.wait_for("built in")
    code, _ = session.finish()
    assert code == 0
    assert files(piece / "out") == cold(piece, "cold")


def test_ctrl_c_stops_cleanly_and_leaves_every_file_whole(piece: Path):
    old = cold(piece, "old")
    session = Session(piece)
    session.wait_for("watching")
    new_score = SCORE.replace("i 4s     gravity_p", "i 4s     gravity_f stretch=1.2")
    save(piece / "piece.drum", new_score)
    session.wait_for("rebuilding")
    time.sleep(0.05)  # somewhere inside the rebuild
    session.process.send_signal(signal.SIGINT)
    code, _ = session.finish()
    assert code == 130
    assert "stopped watching" in "".join(session.stderr)
    assert "Traceback" not in "".join(session.stderr)
    new = cold(piece, "new")
    for name, data in files(piece / "out").items():
        assert data in (old[name], new[name]), f"{name} is neither version"
    assert not [p for p in (piece / "out").iterdir() if p.name.startswith(".drumc-")]


def test_ctrl_c_while_waiting(piece: Path):
    session = Session(piece)
    session.wait_for("watching")
    session.process.send_signal(signal.SIGINT)
    code, _ = session.finish()
    assert code == 130
    assert files(piece / "out") == cold(piece, "cold")


def test_max_rebuilds_needs_watch(piece: Path):
    result = drumc("build", "piece.drum", "-o", "out", "--max-rebuilds", "1", cwd=piece)
    assert result.returncode == 2
    assert "--max-rebuilds needs --watch" in result.stderr
    assert not (piece / "out").exists()


def test_max_rebuilds_is_validated(piece: Path):
    result = drumc("build", "piece.drum", "--watch", "--max-rebuilds", "0", cwd=piece)
    assert result.returncode == 2
    assert "--max-rebuilds" in result.stderr and "Traceback" not in result.stderr


def test_missing_extra_is_one_line(piece: Path):
    code = (
        "import sys; sys.modules['watchfiles'] = None\n"
        "from drumc.cli import main\n"
        "sys.exit(main(['build', 'piece.drum', '-o', 'out', '--watch']))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=piece, capture_output=True, text=True, timeout=TIMEOUT
    )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "error: --watch needs watchfiles, which is not installed: pip install 'drumc[watch]'"
    ]
    assert not (piece / "out").exists()


KIT_SCORE = """orchestra "kit"
tempo 120
origin 0.5s
anchor impact
i 1:1    single R on=snare
i 1:2    single L on=hihat
i 1:3    single K
"""


def test_a_kit_score_builds_per_arm_as_a_cold_build_does(tmp_path: Path):
    (tmp_path / "piece.drum").write_text(KIT_SCORE)
    session = Session(tmp_path, "--max-rebuilds", "1")
    session.wait_for("watching")
    assert files(tmp_path / "out") == cold(tmp_path, "cold0")
    assert "piece.K.angles.txt" in files(tmp_path / "out")
    save(tmp_path / "piece.drum", KIT_SCORE.replace("1:3    single K", "1:4    single K"))
    session.wait_for("built in")
    code, stdout = session.finish()
    assert code == 0
    assert files(tmp_path / "out") == cold(tmp_path, "cold1")
    assert stdout.count("safety: arm K: ok") == 2


def test_a_kit_edit_rewrites_only_the_arms_it_changes(tmp_path: Path):
    # The right hand plays last, so moving the pedal's note leaves every other arm's
    # stream as it was: their own files stay as they are; the kit's files and the
    # manifest are written anew, and the set is a cold build's.
    score = KIT_SCORE + "i 2:1    single R on=snare\n"
    (tmp_path / "piece.drum").write_text(score)
    session = Session(tmp_path, "--max-rebuilds", "1")
    session.wait_for("watching")
    before = identities(tmp_path / "out")
    save(tmp_path / "piece.drum", score.replace("1:3    single K", "1:4    single K"))
    report = session.wait_for("built in")[-1]
    code, _ = session.finish()
    assert code == 0
    assert files(tmp_path / "out") == cold(tmp_path, "cold1")
    after = identities(tmp_path / "out")
    hands = [name for name in after if name.startswith(("piece.R.", "piece.L."))]
    pedal = [name for name in after if name.startswith("piece.K.")]
    assert len(hands) >= 8 and len(pedal) == len(hands) // 2
    assert all(after[name] == before[name] for name in hands)
    assert all(after[name] != before[name] for name in pedal)
    assert after["piece.manifest.json"] != before["piece.manifest.json"]
    assert f"{len(hands)} unchanged" in report
