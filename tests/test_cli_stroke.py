"""`drumc stroke` run as a real subprocess."""

import csv
from pathlib import Path

import numpy as np
import pytest
from cli_run import drumc as run_drumc

from drumc import cli, frontend, library
from drumc.cli import main
from drumc.commands.stroke import build_spec
from drumc.lang.parser import parse_orchestra
from drumc.lang.resolve import resolve_orchestra
from drumc.physics.engine import simulate
from drumc.physics.profiles import Constant, Curve, Pulse, Sum
from drumc.physics.spec import BounceStroke, OscillatorStroke, Restore
from drumc.physics.stick import Drum


def drumc(*args):
    return run_drumc("stroke", *args, timeout=120)


def drumc_in_process(*args):
    """main() in this process: the same parser and run(), without the interpreter start-up."""
    return main(["stroke", *args])


def _read(folder: Path):
    angles = np.loadtxt(folder / "stroke.txt")
    with open(folder / "impacts.csv", newline="") as handle:
        rows = list(csv.reader(handle))
    return angles, rows


def test_library_stroke_by_name(tmp_path):
    done = drumc("gravity_f", "-o", str(tmp_path))
    assert done.returncode == 0, done.stderr
    angles, rows = _read(tmp_path)
    expected = library.simulate(frontend.rdp_strokes()["gravity_f"])
    np.testing.assert_allclose(angles, expected.angles, atol=1e-15)
    assert rows[0] == ["time_s", "speed_rad_s"]
    times = np.array([float(r[0]) for r in rows[1:]])
    speeds = np.array([float(r[1]) for r in rows[1:]])
    np.testing.assert_allclose(times, expected.impact_times, atol=1e-9)
    np.testing.assert_allclose(speeds, expected.impact_speeds, atol=1e-6)
    assert np.all(speeds > 0)


def test_stroke_from_options(tmp_path):
    code = drumc_in_process(
        "--theta0",
        "0.3",
        "--omega0",
        "-1",
        "--restitution",
        "0.7",
        "--grip",
        "curve(0 0, 0.5 0, 0.6 180, 1 20)",
        "--gravity",
        "9.8 + pulse(period=0.4 duty=5% amp=2)",
        "--length",
        "1500",
        "--restore-after-impacts",
        "4",
        "--restore-duration",
        "0.2",
        "-o",
        str(tmp_path),
    )
    assert code == 0
    angles, rows = _read(tmp_path)
    spec = BounceStroke(
        theta0=0.3,
        omega0=-1.0,
        drum=Drum(0.07, 0.7),
        length_samples=1500,
        grip=Curve(((0.0, 0.0), (0.5, 0.0), (0.6, 180.0), (1.0, 20.0))),
        gravity=Sum((Constant(9.8), Pulse(period=0.4, duty=0.05, amplitude=2.0))),
        restore=Restore(duration=0.2, after_impacts=4),
    )
    np.testing.assert_allclose(angles, simulate(spec).angles, atol=1e-10)
    assert len(rows) == 1 + 4


def test_a_stick_resting_on_the_head_reads_back_exactly_at_theta_max(tmp_path):
    # 10 decimals used to round the head angle -0.262255158875... down, below the head.
    assert drumc_in_process("--no-restore", "--length", "3000", "-o", str(tmp_path)) == 0
    angles, _ = _read(tmp_path)
    floor = simulate(BounceStroke(length_samples=3000, restore=None)).floor
    assert angles.min() == floor and np.count_nonzero(angles == floor) > 100


def test_oscillator_from_options(tmp_path):
    code = drumc_in_process(
        "--model",
        "oscillator",
        "--y0",
        "-4",
        "--constraint",
        "0.1",
        "--restitution",
        "0.4",
        "--hit",
        "1.0:-2",
        "--length",
        "2000",
        "-o",
        str(tmp_path),
    )
    assert code == 0
    angles, _ = _read(tmp_path)
    spec = OscillatorStroke(
        y0=-4.0, constraint=0.1, restitution=0.4, hits=((1.0, -2.0),), length_samples=2000
    )
    np.testing.assert_allclose(angles, simulate(spec).angles, atol=1e-10)


BAD_OPTIONS = [
    (["gravty_f"], "did you mean 'gravity_f'"),
    (["--restitution", "-0.86"], "magnitude"),
    (["--restitution", "1.5"], "restitution must be in (0, 1]"),
    (["--theta0", "-1"], "theta0 must be >="),
    (["--grip", "pulse(period=0.4)"], "--grip 'pulse(period=0.4)': pulse(...) needs duty"),
    (["--gravity", "curve(0 9.8, 0.5)"], "a curve point is [linear|step|exp] TIME VALUE"),
    (["--grip", "20000"], "grip values must be in [-10000, 10000], got 20000"),
    (["--grip", "inf"], "grip must be a number, curve(...), pulse(...) or a sum of them"),
    (["--grip", "curve(0 1"], "--grip 'curve(0 1': unexpected end of file"),
    (["--stick", "minibal"], "unknown stick 'minibal'"),
    (["--constraint-side", "upper"], "--constraint-side does not apply to the bounce model"),
    (["--pivot", "0.39"], "0 < pivot < length = 0.39 m"),
    (["--drum-height", "0.27"], "0 < height < pivot = 0.27 m"),
    (["--theta0", "nan"], "theta0 must be a finite number"),
    (["--restitution", "nan"], "restitution must be a finite number"),
    (["--length", "10000000000"], "length_samples must be an integer in [2, 3600000]"),
    (["--pivot", "0.5"], "pivot must lie on the stick"),
    (["prep", "--theta0", "0.1"], "does not apply to the sigmoid model"),
    (["--no-restore", "--restore-at", "1"], "--no-restore cannot be combined"),
    (["--length", "x"], "invalid int value"),
]


def _check_error(code, stderr, needle, out):
    assert code == 2
    assert needle in stderr
    assert "Traceback" not in stderr
    assert not out.exists()
    assert len([line for line in stderr.splitlines() if "error:" in line]) == 1
    if "invalid int value" not in needle:  # argparse's own errors come with its usage
        assert [line for line in stderr.splitlines() if not line.startswith("  hint:")] == [
            stderr.splitlines()[0]
        ]


@pytest.mark.parametrize(("args", "needle"), [BAD_OPTIONS[0], BAD_OPTIONS[4], BAD_OPTIONS[-1]])
def test_bad_options_exit_2_with_a_one_line_error(tmp_path, args, needle):
    done = drumc(*args, "-o", str(tmp_path / "out"))
    _check_error(done.returncode, done.stderr, needle, tmp_path / "out")


@pytest.mark.parametrize(("args", "needle"), BAD_OPTIONS)
def test_bad_options_in_process(tmp_path, capsys, args, needle):
    try:
        code = main(["stroke", *args, "-o", str(tmp_path / "out")])
    except SystemExit as exit_:  # argparse's own usage errors
        code = exit_.code
    _check_error(code, capsys.readouterr().err, needle, tmp_path / "out")


def test_help_documents_the_profile_syntax(capsys):
    with pytest.raises(SystemExit) as exit_:
        drumc_in_process("--help")
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert "curve(0 0, 1.5s 0, 1.6s 180, 2s 20)" in out and "pulse(period=" in out
    assert "shapes the segment\n" in out and "that ends at it" in out


@pytest.mark.parametrize(
    "text",
    [
        "curve(0s 40, step 0.6s 120)",
        "curve(0 150, 0.5s 150, exp 0.9s 20, linear 1s 0)",
        "20 + pulse(period=0.4s duty=5% amp=189 phase=10ms)",
        "none",
    ],
)
def test_a_grip_option_means_what_the_same_text_means_in_an_orchestra(text):
    args = cli.build_parser().parse_args(["stroke", "--grip", text, "-o", "out"])
    orchestra = resolve_orchestra(parse_orchestra(f"stroke s grip={text}\n"))
    assert build_spec(args).grip == orchestra.strokes["s"].grip


def test_a_shape_word_shapes_the_segment_that_ends_at_its_point():
    args = cli.build_parser().parse_args(
        ["stroke", "--grip", "curve(0 40, step 0.6 120)", "-o", "x"]
    )
    grip = build_spec(args).grip
    assert grip == Curve(((0.0, 40.0), (0.6, 120.0)), ("step",))
    assert list(grip(np.array([0.3, 0.59, 0.6]))) == [40.0, 40.0, 120.0]


def test_stroke_renders_audio_and_plot(tmp_path):
    import soundfile

    from drumc.render.audio import render_onsets

    assert drumc_in_process("single", "-o", str(tmp_path), "--plot-format", "svg") == 0
    result = library.simulate(frontend.rdp_strokes()["single"])
    audio, rate = soundfile.read(tmp_path / "stroke.wav", dtype="float32")
    assert rate == 44100 and abs(len(audio) - (result.duration + 1.0) * rate) <= 1
    expected = render_onsets(result.impact_times, result.impact_speeds, result.duration + 1.0)
    np.testing.assert_allclose(audio, expected, atol=2.0 / 32768)  # PCM_16 quantisation
    assert (tmp_path / "stroke.svg").read_text().lstrip().startswith("<?xml")


def test_stroke_without_renderings_writes_only_text(tmp_path):
    assert drumc_in_process("single", "-o", str(tmp_path), "--no-audio", "--no-plot") == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["impacts.csv", "stroke.txt"]
