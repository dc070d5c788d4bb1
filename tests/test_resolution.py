"""Encoder-resolution warning: bounce heights of a hand-built stream, and the CLI's one line."""

import subprocess
import sys

import numpy as np
import pytest

from drumc.controller import Controller
from drumc.render.resolution import bounce_heights, resolution_warning, unresolved
from drumc.stream import Marker, MotorStream, Onset

FLOOR = -0.26
CPR = 652.0  # counts/rad: one count is 1/652 ≈ 0.00153 rad


def hand_built():
    """Impacts at 10.5, 20.5, 30.2, 30.7 and 50.5 ms, with bounces of known heights.

    After 10.5 ms the stick rises 0.01 rad (sample 15), after 20.5 ms 0.001 rad
    (sample 25), 30.2 and 30.7 ms share sample 31 (the first has no sample of its
    own: height 0), after 30.7 ms 0.002 rad (sample 35); the note ends at 45 ms
    and the preparation after it lifts the stick 0.3 rad, which is no bounce, so
    the impact at 50.5 ms (inside the preparation's samples) rises 0.3 rad.
    """
    angles = np.full(70, FLOOR)
    angles[15], angles[25], angles[35] = FLOOR + 0.01, FLOOR + 0.001, FLOOR + 0.002
    angles[45:] = np.linspace(FLOOR, FLOOR + 0.3, 25)
    times = [0.0105, 0.0205, 0.0302, 0.0307, 0.0505]
    onsets = tuple(Onset(t, 1.0, 0, "single") for t in times)
    markers = (Marker(0.0, "single", "note", 0), Marker(0.045, "prep single", "prep", 1))
    controller = Controller(counts_per_rad=CPR)
    return MotorStream("piece", angles, onsets, markers, controller)


def test_bounce_heights_by_hand():
    heights = bounce_heights(hand_built(), FLOOR)
    np.testing.assert_allclose(heights, [0.01, 0.001, 0.0, 0.002, 0.3], atol=1e-12)


def test_count_and_warning_text():
    stream = hand_built()
    # 0.01·652 = 6.5 and 0.002·652 = 1.3 counts resolve; 0.652 and 0 counts do not.
    assert unresolved(stream, FLOOR) == 2
    assert resolution_warning(stream, FLOOR) == (
        "drumc: warning: 2 impacts bounce less than one encoder count "
        "(0.0015 rad at 652 counts/rad); the arm cannot resolve them"
    )


def test_impacts_out_of_order_and_a_single_one():
    stream = hand_built()
    shuffled = MotorStream(
        "piece",
        stream.angles,
        tuple(reversed(stream.onsets)),
        stream.markers,
        stream.controller,
    )
    np.testing.assert_allclose(
        bounce_heights(shuffled, FLOOR), [0.3, 0.002, 0.0, 0.001, 0.01], atol=1e-12
    )
    # The impact at 20.5 ms alone, the stream ending at 30 ms: its bounce is 0.652 counts.
    one = MotorStream("p", stream.angles[:30], stream.onsets[1:2], (), stream.controller)
    assert resolution_warning(one, FLOOR).startswith("drumc: warning: 1 impact bounces less")


def test_no_impacts_no_warning():
    stream = MotorStream("p", np.zeros(10), (), (), Controller())
    assert bounce_heights(stream, 0.0).shape == (0,) and resolution_warning(stream, 0.0) is None


@pytest.mark.parametrize("command", ["check", "build"])
def test_cli_warns_on_stderr_and_exits_0(tmp_path, command):
    score = tmp_path / "piece.drum"
    score.write_text('orchestra "rdp"\ni 0.5s gravity_pp\n', encoding="utf-8")
    args = ["-o", str(tmp_path / "out"), "--only", "onsets"] if command == "build" else []
    result = subprocess.run(
        [sys.executable, "-m", "drumc.cli", command, str(score), *args],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    (line,) = result.stderr.splitlines()
    assert line.startswith("drumc: warning: ") and "less than one encoder count" in line
    assert "counts/rad); the arm cannot resolve them" in line
