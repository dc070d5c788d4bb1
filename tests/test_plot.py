"""Plots: valid PNG/SVG files, envelope thinning, the command, and a missing matplotlib."""

import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from drumc import cli
from drumc.controller import Controller
from drumc.errors import DrumcError, ParameterError
from drumc.physics.spec import SigmoidStroke, StrokeResult
from drumc.render import load_all, plot
from drumc.stream import Marker, MotorStream, Onset

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
EXAMPLES = Path(__file__).resolve().parent.parent / "scores" / "examples"


def _result():
    t = np.arange(1500) / 1000
    angles = -0.2623 + 0.3 * np.abs(np.cos(2 * np.pi * t))
    return StrokeResult(
        angles=angles,
        impact_times=np.array([0.25, 0.75, 1.25]),
        impact_speeds=np.array([3.0, 2.0, 1.0]),
        grip=np.where(t < 0.5, 150.0, 0.0),
        spec=SigmoidStroke(),
        floor=-0.2623,
    )


def _stream(n=3000):
    onsets = (Onset(0.5, 3.0, 0, "single"), Onset(2.0, 1.0, 1, "gravity_pp"))
    markers = (Marker(0.4, "single", "note", 0), Marker(1.9, "gravity_pp", "note", 1))
    return MotorStream("piece", np.sin(np.arange(n) / 300) * 0.2, onsets, markers, Controller())


def _is_svg(path):
    return ET.parse(path).getroot().tag.endswith("svg")


def test_stroke_plot_png_and_svg(tmp_path):
    import matplotlib.image

    png = plot.plot_stroke(_result(), tmp_path / "s.png", title="test")
    assert png.read_bytes()[:8] == PNG_MAGIC
    height, width = matplotlib.image.imread(png).shape[:2]
    assert (width, height) == (1200, 720)
    assert _is_svg(plot.plot_stroke(_result(), tmp_path / "s.svg"))


def test_svg_is_reproducible(tmp_path):
    a = plot.plot_stroke(_result(), tmp_path / "a.svg").read_bytes()
    b = plot.plot_stroke(_result(), tmp_path / "b.svg").read_bytes()
    assert a == b


def test_stream_plot_window_and_grip(tmp_path):
    stream = _stream()
    grip = np.linspace(0, 100, 3000)
    path = plot.plot_stream(stream, tmp_path / "w.png", grip=grip, start=0.3, end=1.0)
    assert path.read_bytes()[:8] == PNG_MAGIC
    with pytest.raises(ParameterError, match="holds no samples"):
        plot.plot_stream(stream, tmp_path / "x.png", start=10.0, end=11.0)
    # An open end is the stream's end, not "None".
    with pytest.raises(ParameterError, match=r"plot window 10\.\.3 s holds no samples of the 3 s"):
        plot.plot_stream(stream, tmp_path / "x.png", start=10.0)


def test_envelope_keeps_extremes_and_order():
    rng = np.random.default_rng(0)
    y = rng.normal(size=100_003)
    t = np.arange(len(y)) / 1000
    tt, yy = plot.envelope(t, y)
    assert len(yy) <= plot.MAX_POINTS
    assert yy.max() == y.max() and yy.min() == y.min()
    assert np.all(np.diff(tt) >= 0)
    short_t, short_y = plot.envelope(t[:100], y[:100])
    assert np.array_equal(short_y, y[:100])


def test_bad_suffix(tmp_path):
    with pytest.raises(ParameterError, match=r"\.png or \.svg"):
        plot.plot_stroke(_result(), tmp_path / "s.jpg")


@pytest.fixture
def no_matplotlib(monkeypatch):
    for name in (
        "matplotlib",
        "matplotlib.figure",
        "matplotlib.backends",
        "matplotlib.backends.backend_agg",
    ):
        monkeypatch.setitem(sys.modules, name, None)  # import now raises ImportError


def test_missing_matplotlib_is_one_clear_error(tmp_path, no_matplotlib, capsys):
    with pytest.raises(DrumcError, match="needs matplotlib") as info:
        plot.plot_stroke(_result(), tmp_path / "s.png")
    assert info.value.format() == (
        "error: plotting needs matplotlib, which is not installed: pip install 'drumc[plot]'"
    )
    assert cli.main(["plot", "single", "-o", str(tmp_path / "s.png")]) == 2
    err = capsys.readouterr().err
    assert "error: plotting needs matplotlib" in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())


def test_a_broken_matplotlib_is_not_called_missing(tmp_path, monkeypatch):
    real_import = __import__

    def failing(name, *args, **kwargs):
        if name.startswith("matplotlib"):
            raise ImportError("cannot import name 'agl' from 'fontTools'", name="fontTools")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr("builtins.__import__", failing)
    with pytest.raises(DrumcError) as info:
        plot.plot_stroke(_result(), tmp_path / "s.png")
    assert info.value.format() == (
        "error: matplotlib is installed but cannot be imported: "
        "cannot import name 'agl' from 'fontTools'"
    )


def test_command_plots_a_library_stroke(tmp_path, capsys):
    out = tmp_path / "single.svg"
    assert cli.main(["plot", "single", "-o", str(out)]) == 0
    assert _is_svg(out) and f"wrote {out}" in capsys.readouterr().out


def test_command_plots_a_note_range_of_a_score(tmp_path, capsys):
    out = tmp_path / "bars.png"
    assert cli.main(["plot", str(EXAMPLES / "bars.drum"), "--notes", "0-1", "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == PNG_MAGIC
    assert cli.main(["plot", str(EXAMPLES / "bars.drum"), "--notes", "500", "-o", str(out)]) == 2
    assert "--notes 500-500: the score has notes 0.." in capsys.readouterr().err


def test_command_plots_each_arm_of_a_kit_score_over_the_kits_note_window(tmp_path, capsys):
    kit = str(EXAMPLES / "kit.drum")
    out = tmp_path / "kit.svg"
    assert cli.main(["plot", kit, "--notes", "2-9", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    for arm in "RLK":
        assert _is_svg(tmp_path / f"kit.{arm}.svg") and f"kit.{arm}.svg" in printed
    assert not out.exists()
    assert cli.main(["plot", kit, "--arm", "L", "-o", str(out)]) == 0
    assert _is_svg(out)


def test_a_kit_note_window_holds_the_first_hits_its_timeline_lists():
    from drumc.commands.plot import kit_note_window
    from drumc.compiler import compile_score

    compilation = compile_score(EXAMPLES / "kit.drum")
    # drumc check --timeline of kit.drum: notes 0 and 1 hit at 0.4997 s, notes 2-9
    # from 0.8127 s (note 2, arm R) to 2.3747 s (note 9), note 11 at 2.6877 s.
    start, end = kit_note_window(compilation, 2, 9)
    assert 0.4997 < start <= 0.8127 and 2.3747 <= end < 2.6877


@pytest.mark.parametrize(
    "args, message",
    [
        (["--arm", "X"], "--arm X: the kit's arms are R, L, K"),
        (["--notes", "5-900"], "--notes 5-900: the score has notes 0..44"),
    ],
)
def test_kit_plot_errors(tmp_path, capsys, args, message):
    out = str(tmp_path / "k.png")
    assert cli.main(["plot", str(EXAMPLES / "kit.drum"), *args, "-o", out]) == 2
    assert message in capsys.readouterr().err


def test_arm_is_refused_on_one_stick(tmp_path, capsys):
    out = str(tmp_path / "b.png")
    assert cli.main(["plot", str(EXAMPLES / "bars.drum"), "--arm", "R", "-o", out]) == 2
    assert "plays one stick, not a kit" in capsys.readouterr().err


def test_command_rejects_windows_for_strokes(tmp_path, capsys):
    assert cli.main(["plot", "single", "--start", "1", "-o", str(tmp_path / "a.png")]) == 2
    assert "apply to scores" in capsys.readouterr().err


def test_registered_as_an_extra(tmp_path):
    renderer = load_all()["plot"]
    assert (renderer.suffix, renderer.extra) == (".png", "plot")
    renderer.write(_stream(), tmp_path / "piece.png", {})
    assert (tmp_path / "piece.png").read_bytes()[:8] == PNG_MAGIC


def test_the_installed_drumc_script_plots_a_stroke_and_a_note_range(tmp_path):
    """The console script pip installed (not python -m), as a user types it."""
    import subprocess

    script = Path(sys.executable).with_name("drumc")
    assert script.exists(), "the drumc console script is installed next to python"

    def run(*args):
        return subprocess.run([script, *args], capture_output=True, text=True, timeout=120)

    svg, png = tmp_path / "single.svg", tmp_path / "range.png"
    done = run("plot", "single", "-o", svg)
    assert (done.returncode, done.stderr, done.stdout) == (0, "", f"wrote {svg}\n")
    assert ET.parse(svg).getroot().tag == "{http://www.w3.org/2000/svg}svg"
    done = run("plot", EXAMPLES / "bars.drum", "--notes", "2-5", "-o", png)
    assert done.returncode == 0 and png.read_bytes()[:8] == PNG_MAGIC
    done = run("plot", "singel", "-o", tmp_path / "x.png")
    assert done.returncode == 2 and done.stdout == "" and "did you mean" in done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "x.png").exists()
    assert run("--version").stdout.startswith("drumc ")


# ---------------------------------------------------------------- the music in the plot
def _crescendo():
    from drumc.compiler import compile_program_full
    from drumc.frontend import program_from_text

    text = """origin 1s
tempo 120
meter 3/4
dynamics 1:1 pp -> f until 4:1
repeat 9 1:1 every=1b {
  i 0 single dur=1/2b
}
"""
    return compile_program_full(program_from_text(text, "c.drum")).stream


def test_stream_plot_has_a_first_impact_lane_with_the_crescendo():
    stream = _crescendo()
    fig = plot.stream_figure(stream, grip=stream.grip)
    angle, lane, grip = fig.axes
    assert "first impact" in lane.get_ylabel() and "grip" in grip.get_ylabel()
    times, speeds = lane.lines[0].get_data()
    firsts = {}
    for onset in stream.onsets:
        firsts.setdefault(onset.note, (onset.time, onset.speed))
    assert list(times) == [t for t, _ in firsts.values()]
    assert list(speeds) == [v for _, v in firsts.values()]
    assert np.all(np.diff(speeds) > 0)  # the crescendo rises in the lane


def test_bar_lines_and_numbers_where_the_score_is_metric():
    stream = _crescendo()  # 3/4 at 120 bpm from 1 s: bars start 1.5 s apart
    fig = plot.stream_figure(stream)
    angle = fig.axes[0]
    numbers = [text.get_text() for text in angle.texts if text.get_text().isdigit()]
    assert numbers == ["1", "2", "3"]
    bars = plot.bar_starts(stream.tempo_map, 0.0, stream.duration)
    assert [(b, round(s, 9)) for b, s in bars[:3]] == [(1, 1.0), (2, 2.5), (3, 4.0)]
    for ax in fig.axes:  # full-height lines in every panel, in data x and axes y
        (lines,) = [c for c in ax.collections if len(c.get_segments()) == len(bars)]
        assert [round(seg[0][0], 9) for seg in lines.get_segments()[:3]] == [1.0, 2.5, 4.0]
        assert all(
            seg[0][0] == seg[1][0] and (seg[0][1], seg[1][1]) == (0, 1)
            for seg in lines.get_segments()
        )
        assert lines.get_transform() == ax.get_xaxis_transform()
    assert angle.get_ylim()[1] < 1.0  # the bar lines do not stretch the angle's limits


def test_free_time_has_no_bar_lines():
    fig = plot.stream_figure(_stream())
    assert not plot.is_metric(_stream().tempo_map)
    assert not [t for t in fig.axes[0].texts if t.get_text().isdigit()]
    assert len(fig.axes) == 2  # no grip: angle and the first-impact lane


def test_the_whole_stream_envelope_read_in_blocks_is_the_whole_array_envelope():
    from drumc.render.plot import envelope, stream_envelope

    for n in (3999, 4001, 70001, 200_003):
        angles = np.sin(np.arange(n) / 300.0) * 0.2 + np.random.default_rng(n).normal(0, 0.01, n)
        stream = MotorStream("piece", angles, (), (), Controller(), grip=angles * 3)
        for grip in (False, True):
            want = envelope(stream.times, stream.grip if grip else stream.angles)
            got = stream_envelope(stream, grip=grip)
            np.testing.assert_array_equal(got[0], want[0])
            np.testing.assert_array_equal(got[1], want[1])


def _impact_marks(ax):
    (marks,) = [line for line in ax.lines if line.get_marker() == "v"]
    return marks.get_data()


def test_kit_impacts_are_marked_on_the_head_of_the_drum_each_strikes(monkeypatch, tmp_path):
    from drumc.compiler import compile_score

    compilation = compile_score(EXAMPLES / "kit.drum")
    figures = []
    monkeypatch.setattr(plot, "save_figure", lambda fig, path: figures.append(fig) or path)
    several = 0
    for arm in compilation.arms.values():
        stream = arm.stream
        plot.plot_whole(stream, tmp_path / "arm.png")
        whole = figures.pop().axes[0]
        window = plot.stream_figure(stream, floor=arm.assembly.floor).axes[0]
        for ax in (whole, window):
            times, heights = _impact_marks(ax)
            # The stick is on the head at an impact: the stream's own angle there is the
            # height of the drum it strikes (independent of the kit's head bookkeeping),
            # to within the ~10 mrad a 1 kHz sample moves at impact speed; the drums lie
            # 40-120 mrad apart.
            on_head = np.interp(times, stream.times, stream.angles)
            assert np.allclose(heights, on_head, atol=0.01)
        several += len(np.unique(np.round(heights, 4))) > 1
    assert several  # some arm strikes drums at different heights: the test can tell


def test_a_kit_builds_plot_names_its_arm_in_the_title(monkeypatch, tmp_path):
    from drumc.compiler import compile_score
    from drumc.render.arms import _items

    compilation = compile_score(EXAMPLES / "kit.drum")
    titles = []

    def saved(fig, path):
        titles.append(fig.axes[0].get_title())

    monkeypatch.setattr(plot, "save_figure", saved)
    for arm, stream, options in _items(compilation, load_all()["plot"], {}, lambda c: {}):
        plot.write(stream, tmp_path / f"{arm}.png", options)
    assert titles == [f"kit, arm {arm}" for arm in compilation.arms]
