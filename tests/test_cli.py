"""`drumc check` / `drumc build` run as a user would: a subprocess of the real CLI."""

import contextlib
import csv
import os
import stat
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from cli_run import drumc

from drumc import cli
from drumc.controller import Controller
from drumc.errors import ParameterError
from drumc.render import load_all
from drumc.render.publish import score_name, write_all
from drumc.stream import MotorStream, Onset

GOOD = """\
orchestra "rdp"
home 0rad
i 0.5s   single
i +0.3s  gravity_mf
i 7s     gravity_p   stretch=0.5 reverse
"""

# The third note starts before the second has ended (gravity_mf lasts 5 s).
OVERLAP = """\
orchestra "rdp"
home 0rad
i 0.5s   single
i +      gravity_mf
i 1s     gravity_p
"""

TYPO = """\
orchestra "rdp"
i 0.5s   singel
"""


def only_resolution_warning(stderr: str) -> bool:
    """stderr is empty or the one encoder-resolution warning (the tails of bounce trains)."""
    lines = stderr.splitlines()
    return not lines or (len(lines) == 1 and "less than one encoder count" in lines[0])


@pytest.fixture
def score(tmp_path):
    def write(text, name="piece.drum"):
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return write


def test_help_of_every_command_is_complete():
    top = drumc("--help")
    assert top.returncode == 0 and "check" in top.stdout and "build" in top.stdout
    for command in ("check", "build"):
        result = drumc(command, "--help")
        assert result.returncode == 0 and result.stderr == ""
        assert "FILE" in result.stdout
    build = drumc("build", "--help").stdout
    for flag in ("--only", "--no-angles", "--no-onsets", "--timeline", "-o DIR"):
        assert flag in build


def test_check_prints_one_line_and_writes_nothing(score, tmp_path):
    path = score(GOOD)
    before = sorted(tmp_path.iterdir())
    result = drumc("check", path, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert only_resolution_warning(result.stderr)
    (line,) = result.stdout.splitlines()
    assert line.startswith("OK piece: ") and "3 notes" in line and "safety ok" in line
    assert sorted(tmp_path.iterdir()) == before


def test_build_writes_angles_and_onsets(score, tmp_path):
    out = tmp_path / "out"
    result = drumc("build", score(GOOD), "-o", out, "--only", "angles,onsets")
    assert result.returncode == 0, result.stderr
    angles = np.loadtxt(out / "piece.angles.txt")
    with open(out / "piece.onsets.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0])[:2] == ["time_s", "speed_rad_s"]
    assert {row["line"] for row in rows} == {"3", "4", "5"}
    times = np.array([float(r["time_s"]) for r in rows])
    assert np.all(np.diff(times) > 0) and times[-1] < len(angles) / 1000
    # Every onset is at the drumhead: the samples around it are the lowest nearby.
    head = angles.min()
    for t in times[:5]:
        i = int(t * 1000)
        assert min(angles[i], angles[i + 1]) - head < 0.01
    assert "wrote" in result.stdout and "safety: ok" in result.stdout
    assert only_resolution_warning(result.stderr)  # no progress lines off a terminal
    assert sorted(p.name for p in out.iterdir()) == ["piece.angles.txt", "piece.onsets.csv"]


def test_two_builds_are_byte_identical(score, tmp_path):
    path = score(GOOD)
    for folder in ("a", "b"):
        result = drumc("build", path, "-o", tmp_path / folder, "--only", "angles,onsets")
        assert result.returncode == 0, result.stderr
    for name in ("piece.angles.txt", "piece.onsets.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_source_error_exit_code_stderr_and_caret(score, tmp_path):
    result = drumc("check", score(OVERLAP))
    assert result.returncode == 2 and result.stdout == ""
    assert "piece.drum:5:" in result.stderr and "which must hit first" in result.stderr
    assert "^" in result.stderr and "Traceback" not in result.stderr


def test_unknown_stroke_names_its_line_without_traceback(score):
    result = drumc("check", score(TYPO))
    assert result.returncode == 2
    assert "piece.drum:2:" in result.stderr and "Traceback" not in result.stderr


def test_failed_build_leaves_previous_outputs_byte_identical(score, tmp_path):
    out = tmp_path / "out"
    good = drumc("build", score(GOOD), "-o", out, "--only", "angles,onsets")
    assert good.returncode == 0, good.stderr
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    bad = drumc("build", score(OVERLAP), "-o", out, "--only", "angles,onsets")
    assert bad.returncode == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_failed_build_creates_no_folder(score, tmp_path):
    result = drumc("build", score(OVERLAP), "-o", tmp_path / "never")
    assert result.returncode == 2 and not (tmp_path / "never").exists()


def test_timeline_lists_notes_in_beats_and_seconds(score, tmp_path):
    result = drumc("build", score(GOOD), "--timeline", "--only", "onsets", "-o", tmp_path / "t")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].split()[:3] == ["#", "line", "event"]
    # index, line, stroke, bar:beat, beats, start s, duration s (tempo 60 by default),
    # then the first impact: the single's drop from level takes 114 ms
    assert lines[1].split() == ["0", "3", "single", "1:1.5", "0.500", "0.5000", "0.4540", "0.6144"]
    assert lines[2].split()[5:7] == ["1.2540", "5.0000"]
    assert lines[3].endswith("stretch=0.5 reverse")
    assert lines[4].startswith("piece: 9.500 s, 3 notes")


def test_unknown_output_name_is_a_parameter_error(score, tmp_path):
    result = drumc("build", score(GOOD), "-o", tmp_path, "--only", "angels")
    assert result.returncode == 2 and "unknown output 'angels'" in result.stderr
    assert "did you mean 'angles'?" in result.stderr


# ---- staged writing, without the CLI


def _stream():
    onsets = (Onset(0.0125, 3.5, 0, "single"),)
    return MotorStream("s", np.array([0.0, -0.1, -0.2]), onsets, (), Controller())


def test_write_all_renames_only_when_every_output_succeeded(tmp_path):
    def broken(stream, path, options):
        Path(path).write_text("half")
        raise ParameterError("renderer failed")

    (tmp_path / "s.angles.txt").write_text("old")
    angles, onsets = load_all()["angles"], load_all()["onsets"]
    failing = [angles, replace(onsets, write=broken)]
    with pytest.raises(ParameterError):
        write_all(_stream(), failing, tmp_path, "s", {})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.angles.txt"]
    assert (tmp_path / "s.angles.txt").read_text() == "old"


def test_core_file_formats_by_hand(tmp_path):
    write_all(_stream(), [load_all()["angles"], load_all()["onsets"]], tmp_path, "s", {})
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE((tmp_path / "s.angles.txt").stat().st_mode) == 0o666 & ~umask
    assert (tmp_path / "s.angles.txt").read_text() == "0.000000000\n-0.100000000\n-0.200000000\n"
    assert (tmp_path / "s.onsets.csv").read_text() == (
        "time_s,speed_rad_s,note,stroke,line,column\n0.012500000,3.500000,0,single,,\n"
    )


def test_score_name_strips_drum_suffix():
    assert score_name("scores/alive.drum") == "alive"
    assert score_name("x/take.2.drum") == "take.2"


def test_unwritable_output_folder_is_a_clear_error(score, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    result = drumc("build", score(GOOD), "-o", blocker, "--only", "angles")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert f"output folder '{blocker}' is a file, not a folder" in result.stderr
    assert blocker.read_text() == "not a folder"


@pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pseudo-terminal")
def test_progress_goes_to_stderr_only_on_a_terminal(score, tmp_path):
    leader, follower = os.openpty()
    try:
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "drumc.cli",
                "build",
                str(score(GOOD)),
                "-o",
                str(tmp_path / "o"),
                "--only",
                "angles,onsets",
            ],
            stdout=subprocess.PIPE,
            stderr=follower,
            text=True,
            timeout=300,
        )
        os.close(follower)
        follower = None
        chunks = []
        with contextlib.suppress(OSError):  # EIO once the terminal is drained
            while chunk := os.read(leader, 4096):
                chunks.append(chunk)
    finally:
        os.close(leader)
        if follower is not None:
            os.close(follower)
    assert result.returncode == 0
    progress = b"".join(chunks).decode()
    assert "rendering angles" in progress and "rendering onsets" in progress
    assert "rendering" not in result.stdout


# Every class of bad input: (score text, "line:col" of the first error, a message fragment).
BAD_INPUTS = [
    ("i 1:1 single stretch=\n", "1:22", "unexpected end of line"),
    ("i 1s gravty_p\n", "1:6", "did you mean 'gravity_p'"),
    ("i 2s single stretch=1.2m\n", "1:13", "stretch is a plain factor"),
    ("i 1s .\n", "1:1", "nothing to carry"),
    ("meter 3/4\ni 1:4 single\n", "2:3", "beat must be in [1, 4)"),
    ('orchestra "a.orc"\ni 1s single\n', "1:1", "include cycle: a.orc -> b.orc -> a.orc"),
    (
        # The first single gives way 1/4 beat on, but no cut after its hit leaves
        # the stick time to rise to 0.6 rad: an error in bars and beats.
        "tempo 120\nrest 1:1 1b angle=1.2rad\ni + single\ni 1:2.25 single range=head..0.6rad\n",
        "4:1",
        "'single' at 1:2.25 needs 30 ms to rise from -0.252 rad to its start at 0.600 rad",
    ),
    ("i 1s gravity_f\ni 1.1s single\n", "2:1", "'gravity_f' at 1.000 s (line 1), which must hit"),
    ("repeat 1000000 0s every=1s {\n  i 0 single\n}\n", "1:8", "repeat count must be in"),
    ("tempo 60\ni 9000:1 single\n", "2:1", "beyond the 4 h limit"),
    ("i 1s gravity_f gravity=-1e5m/s²\n", "1:24", "gravity values must be in"),
    ("i 1s gravity_f gravity=-1e9m/s²\n", "1:24", "in [-1e+06, 1e+06] m/s²"),
]


def test_every_bad_input_class_is_reported_and_leaves_outputs_alone(score, tmp_path, capsys):
    # In-process through cli.main (a subprocess per case would cost a second each).
    (tmp_path / "a.orc").write_text('include "b.orc"\n', encoding="utf-8")
    (tmp_path / "b.orc").write_text('include "a.orc"\n', encoding="utf-8")
    out = tmp_path / "out"
    assert cli.main(["build", str(score(GOOD)), "-o", str(out), "--no-audio", "--no-plot"]) == 0
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert {"piece.angles.txt", "piece.onsets.csv", "piece.mid"} <= set(before)
    for text, where, fragment in BAD_INPUTS:
        assert cli.main(["build", str(score(text)), "-o", str(out)]) == 2, text
        result = capsys.readouterr()
        head = result.err.splitlines()[0]
        assert f".drum:{where}: error:" in head or f".orc:{where}: error:" in head, head
        assert fragment in result.err and "^" in result.err, result.err
        assert result.out == ""
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before, text


def test_a_misspelt_renderer_option_is_an_error_with_a_suggestion(score, tmp_path):
    out = tmp_path / "o"
    result = drumc("build", score(GOOD), "-o", out, "--set", "midi_nte=40")
    assert result.returncode == 2 and not out.exists()
    assert "no renderer reads 'midi_nte'" in result.stderr and "midi_note" in result.stderr
    ok = drumc("build", score(GOOD), "-o", out, "--only", "midi", "--set", "midi_note=40")
    assert ok.returncode == 0, ok.stderr
    import mido

    (midi,) = out.glob("*.mid")
    notes = {m.note for t in mido.MidiFile(midi).tracks for m in t if m.type == "note_on"}
    assert notes == {40}


def test_without_matplotlib_build_says_it_skips_the_plot(score, tmp_path, monkeypatch, capsys):
    from drumc.cli import main
    from drumc.render import publish

    monkeypatch.setattr(publish, "extra_available", lambda extra: extra != "plot")
    out = tmp_path / "o"
    assert main(["build", str(score(GOOD)), "-o", str(out), "--no-audio"]) == 0
    err = capsys.readouterr().err
    assert "no plot output (needs the 'plot' extra: pip install 'drumc[plot]')" in err
    assert not list(out.glob("*.png")) and list(out.glob("*.mid"))


def test_without_rosbags_build_says_which_extra_to_install(score, tmp_path, monkeypatch, capsys):
    from drumc.cli import main
    from drumc.render import publish

    # Each extra is looked up by the module it needs: make both modules unfindable.
    monkeypatch.setitem(publish.EXTRA_MODULES, "ros", "drumc_test_no_such_module")
    monkeypatch.setitem(publish.EXTRA_MODULES, "plot", "drumc_test_no_such_module")
    out = tmp_path / "o"
    assert main(["build", str(score(GOOD)), "-o", str(out), "--no-audio"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert "drumc: no rosbag output (needs the 'ros' extra: pip install 'drumc[ros]')" in err
    assert "drumc: no plot output (needs the 'plot' extra: pip install 'drumc[plot]')" in err
    assert not list(out.glob("*.mcap")) and list(out.glob("*.trajectory.yaml"))
    assert list(out.glob("*.manifest.json"))


def test_build_help_lists_the_new_outputs():
    text = drumc("build", "--help").stdout
    for name, suffix in (
        ("trajectory", "NAME.trajectory.yaml"),
        ("rosbag", "NAME.mcap"),
        ("manifest", "NAME.manifest.json"),
    ):
        assert name in text and suffix in text and f"--no-{name}" in text


def test_build_help_lists_every_renderer_option_from_the_registry():
    text = drumc("build", "--help").stdout.split("renderer options for --set:")[1]
    for renderer in load_all().values():
        for key in renderer.options:
            assert key in text


def test_a_reader_that_goes_away_is_not_an_error(tmp_path):
    # `drumc check SCORE --timeline | head -1`: the timeline (120 kB, more than a pipe
    # holds) meets a closed pipe; drumc stops quietly with 141, as a shell tool does.
    score = Path(__file__).resolve().parent.parent / "scores" / "examples" / "rudiments.drum"
    child = subprocess.Popen(
        [sys.executable, "-m", "drumc.cli", "check", str(score), "--timeline"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert child.stdout is not None and child.stderr is not None
    first = child.stdout.readline()
    child.stdout.close()
    err = child.stderr.read().decode()
    assert child.wait(timeout=120) == 141
    assert first.split()[:2] == [b"#", b"line"]
    assert "error" not in err and "Traceback" not in err
