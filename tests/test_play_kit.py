"""`drumc play` on a kit score: --arm picks the one stream --udp sends (byte-identical to
the kit build's NAME.ARM.controller.txt of the same passage), --audio plays the whole kit.
Every arm at once, without --arm: tests/test_live_kit.py."""

import sys

import numpy as np
import pytest
import soundfile
from cli_run import drumc
from kit_scores import groove
from test_live import _FakeDevice, _FakeSd, _receiver, free_port

from drumc.live.pacing import schedule
from drumc.render import load_all
from drumc.slicing import compile_slice, parse_position

SCORE = groove()


@pytest.fixture(scope="module")
def score(tmp_path_factory):
    path = tmp_path_factory.mktemp("kitplay") / "groove.drum"
    path.write_text(SCORE)
    return path


def test_play_sends_the_named_arms_passage(score, tmp_path):
    port = free_port()
    receiver = _receiver(port, tmp_path / "live.txt")
    passage = ("--from", "2:1", "--to", "3:2")
    play = drumc("play", score, *passage, "--arm", "L", "--udp", f"127.0.0.1:{port}")
    out, err = receiver.communicate(timeout=60)
    assert play.returncode == 0, play.stderr
    assert receiver.returncode == 0, err
    assert "0 lost, 0 damaged" in out
    build = drumc("build", score, *passage, "--only", "controller", "-o", tmp_path)
    assert build.returncode == 0, build.stderr
    received = (tmp_path / "live.txt").read_bytes()
    assert received == (tmp_path / "groove.L.controller.txt").read_bytes()
    assert received != (tmp_path / "groove.R.controller.txt").read_bytes()


def test_an_unknown_arm_is_one_line(score):
    run = drumc("play", score, "--to", "2:1", "--arm", "X", "--udp", f"127.0.0.1:{free_port()}")
    assert run.returncode == 2 and "Traceback" not in run.stderr
    errors = [line for line in run.stderr.splitlines() if line.startswith("error")]
    assert errors == [
        f"error: no arm 'X': {score} plays a kit of 3 arms (R, L, K); give --arm one of them, "
        "or no --arm to send every arm"
    ]


def test_arm_on_one_stick_is_an_error(tmp_path):
    path = tmp_path / "stick.drum"
    path.write_text("i 0.5s single\n")
    run = drumc("play", path, "--arm", "R", "--udp", f"127.0.0.1:{free_port()}")
    assert run.returncode == 2 and "plays one stick, not a kit" in run.stderr


def test_audio_plays_the_kits_wav(score, tmp_path, monkeypatch):
    from drumc.live import sound

    part = compile_slice(score, parse_position("2:1"), parse_position("2:3"))
    kit = part.program.kit
    options = {"audio_rate": 8000, "seed": 2, "kit": kit}
    wav = tmp_path / "kit.wav"
    load_all()["audio"].write(part.stream, str(wav), {**options, "audio_format": "FLOAT"})
    expected, rate = soundfile.read(wav, dtype="float32")
    assert rate == 8000 and np.abs(expected).max() > 0.01

    monkeypatch.setitem(sys.modules, "sounddevice", _FakeSd)
    _FakeDevice.played = []
    player = sound.player(part.stream, options)
    player.start(schedule(1000, 3.0))  # a long look-ahead: the voices build in time, loaded
    player.wait()
    player.close()
    assert player.underruns == 0
    played = np.concatenate(_FakeDevice.played)
    lead = np.argmax(played != 0) - np.argmax(expected != 0)
    assert 1.0 * 8000 < lead <= 3.06 * 8000  # silence until stream sample 0 is due
    np.testing.assert_array_equal(played[lead : lead + len(expected)], expected)
    assert not np.any(played[lead + len(expected) :])
