"""Live streaming: the frame layout, the receiver's reports, play and receive run by a user."""

import json
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import zlib

import numpy as np
import pytest
from cli_run import drumc

from drumc.errors import DrumcError
from drumc.live import framing, receive
from drumc.live.framing import ELEMENT_INT, KIND_DATA, KIND_END, KIND_HELLO, Frame
from drumc.live.pacing import schedule
from drumc.live.send import Sender, command_chunks
from drumc.render.controller import write_controller_text
from drumc.slicing import compile_slice

SCORE = """\
tempo 120
i 1:1 single
i 1:3 single
"""


@pytest.fixture(scope="module")
def score(tmp_path_factory):
    path = tmp_path_factory.mktemp("live") / "short.drum"
    path.write_text(SCORE)
    return path


@pytest.fixture(scope="module")
def stream(score):
    return compile_slice(score).stream


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_frame_bytes_are_the_documented_layout():
    counts = np.arange(2040, 2060)
    frame = Frame(KIND_DATA, 7, 1_700_000_000_123_456_789, 140, 1000, ELEMENT_INT, counts)
    head = struct.pack(
        ">4sBBBxIqQII", b"DRMC", 1, 1, ord("i"), 7, 1_700_000_000_123_456_789, 140, 1000, 20
    )
    body = head + struct.pack(">20i", *range(2040, 2060))
    expected = body + struct.pack(">I", zlib.crc32(body))
    assert framing.HEADER.size == 36 and len(expected) == 36 + 80 + 4
    assert framing.pack(frame) == expected
    back = framing.unpack(expected)
    assert (back.kind, back.sequence, back.start_ns, back.first, back.rate) == (
        1,
        7,
        1_700_000_000_123_456_789,
        140,
        1000,
    )
    np.testing.assert_array_equal(back.samples, counts)


def test_control_frames_carry_json():
    end = Frame(KIND_END, 3, 0, 40, 1000, info={"samples": 40, "frames": 2})
    data = framing.pack(end)
    (count,) = struct.unpack_from(">I", data, 32)
    assert json.loads(data[36 : 36 + count]) == {"frames": 2, "samples": 40}
    assert framing.unpack(data).info == {"samples": 40, "frames": 2}


def test_a_damaged_frame_fails_its_crc():
    data = bytearray(framing.pack(Frame(KIND_DATA, 1, 0, 0, 1000, ELEMENT_INT, np.arange(5))))
    data[40] ^= 0x01
    with pytest.raises(framing.FrameError, match="CRC32"):
        framing.unpack(bytes(data))
    sock, port = _listening()
    _send_raw(port, [bytes(data)])
    got = receive.collect(sock, wait=2, silence=0.2)
    assert got.corrupt == 1 and any("damaged" in p for p in receive.problems(got))


def _listening():
    port = free_port()
    return receive.bind(f"127.0.0.1:{port}"), port


def _send_raw(port: int, datagrams) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as out:
        for d in datagrams:
            out.sendto(d, ("127.0.0.1", port))


def _frames(stream, chunk=20):
    """Every frame of ``stream`` as the sender makes them (no pacing)."""
    chunks = list(command_chunks(stream, chunk))
    hello = {"name": stream.name, "samples": len(stream.angles)}
    frames = [Frame(KIND_HELLO, 0, 0, 0, 1000, info=hello)]
    for i, (first, values) in enumerate(chunks, start=1):
        frames.append(Frame(KIND_DATA, i, 0, first, 1000, ELEMENT_INT, values))
    return frames


def test_a_lost_chunk_is_reported_and_nothing_written(stream, tmp_path):
    frames = _frames(stream)
    end = Frame(
        KIND_END,
        len(frames),
        0,
        len(stream.angles),
        1000,
        info={
            "samples": len(stream.angles),
            "frames": len(frames) - 1,
            "sha256": "0" * 64,
            "interrupted": False,
        },
    )
    sock, port = _listening()
    kept = frames[:3] + frames[4:] + [end]  # data frame 3 (samples 40..60) lost
    _send_raw(port, [framing.pack(f) for f in kept])
    got = receive.collect(sock, wait=2, silence=0.5)
    sock.close()
    assert got.lost_frames() == 1
    assert receive.missing_ranges(got, len(stream.angles)) == [(40, 60)]
    total = len(stream.angles)
    assert receive.problems(got) == [f"1 chunk(s) lost, 20 of {total} samples missing (40..60)"]


def test_receiver_rebuilds_the_controller_file_byte_for_byte(stream, tmp_path):
    sock, port = _listening()
    from drumc.live.send import UdpSink

    sink = UdpSink(f"127.0.0.1:{port}")
    result = {}
    thread = threading.Thread(
        target=lambda: result.update(got=receive.collect(sock, wait=10, silence=2))
    )
    thread.start()
    report = Sender(stream, [sink], schedule(1000, 0.05), 20).run({"name": stream.name})
    thread.join(15)
    sink.close()
    sock.close()
    got = result["got"]
    assert receive.problems(got) == [] and got.duplicates == 0  # END's repeats are not counted
    assert report.frames == got.frames == -(-len(stream.angles) // 20)
    receive.write(got, tmp_path / "received.txt")
    write_controller_text(stream, tmp_path / "built.txt")
    assert (tmp_path / "received.txt").read_bytes() == (tmp_path / "built.txt").read_bytes()


class _Recorder:
    """A sink that keeps every frame and raises Ctrl-C at its third data frame."""

    label = "recorder"

    def __init__(self, interrupt_at=None):
        self.frames, self.interrupt_at = [], interrupt_at

    def encode(self, frame):
        return framing.pack(frame)

    def send_bytes(self, data):
        frame = framing.unpack(data)
        if frame.kind == KIND_DATA and frame.sequence == self.interrupt_at:
            raise KeyboardInterrupt
        self.frames.append(frame)

    def close(self):
        pass


def test_ctrl_c_still_sends_an_interrupted_end(stream):
    sink = _Recorder(interrupt_at=3)
    report = Sender(stream, [sink], schedule(1000, 0.0), 20).run({})
    assert report.interrupted and report.samples == 40 and report.frames == 2
    kinds = [f.kind for f in sink.frames]
    assert kinds == [KIND_HELLO, KIND_DATA, KIND_DATA] + [KIND_END] * framing.END_REPEATS
    assert sink.frames[-1].info["interrupted"] is True
    got = receive.Reception()
    for f in sink.frames:
        got.add(f, 0)
    assert receive.problems(got)[0] == "the sender was interrupted after 40 samples"


def test_pacing_sends_each_chunk_a_lookahead_before_it_is_due(stream):
    sink = _Recorder()
    plan = schedule(1000, 0.03)
    Sender(stream, [sink], plan, 100).run({})
    data = [f for f in sink.frames if f.kind == KIND_DATA]
    assert [f.start_ns - data[0].start_ns for f in data[:3]] == [0, 100_000_000, 200_000_000]
    assert data[0].start_ns == plan.unix_ns(0)


def test_osc_bundles_are_time_tagged(stream):
    pytest.importorskip("pythonosc")
    from pythonosc.osc_bundle import OscBundle

    from drumc.live.osc import OscSink

    port = free_port()
    sink = OscSink(f"127.0.0.1:{port}")
    values = np.array([2048, 2049, -3])
    frame = Frame(KIND_DATA, 5, 1_700_000_000_250_000_000, 80, 1000, ELEMENT_INT, values)
    bundle = OscBundle(sink.encode(frame))
    sink.close()
    assert bundle.timestamp == pytest.approx(1_700_000_000.25, abs=1e-6)
    (message,) = list(bundle)
    assert message.address == "/drumc/chunk"
    assert message.params == [5, 80, 1000, 2048, 2049, -3]


def test_receive_on_a_port_in_use_is_one_line(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        run = drumc("receive", "--udp", f"127.0.0.1:{port}", "-o", tmp_path / "f.txt")
    assert run.returncode == 2
    assert run.stderr.strip() == f"error: cannot listen on UDP 127.0.0.1:{port}: already in use"
    assert not (tmp_path / "f.txt").exists()


def test_play_to_nobody_is_one_line(score):
    run = drumc("play", score, "--udp", f"127.0.0.1:{free_port()}")
    assert run.returncode == 2
    errors = [line for line in run.stderr.splitlines() if line.startswith("error")]
    assert errors and "nothing receives at udp 127.0.0.1" in errors[0]
    assert "Traceback" not in run.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        ((), "nothing to play to"),
        (("--udp", "localhost"), "not HOST:PORT"),
        (("--udp", "127.0.0.1:99999"), "not HOST:PORT"),
        (("--chunk", "0"), "--chunk"),
    ],
)
def test_bad_play_options_are_one_line(score, args, message):
    run = drumc("play", score, *args)
    assert run.returncode == 2 and message in run.stderr and "Traceback" not in run.stderr


def test_unresolvable_host_is_one_line(monkeypatch):
    from drumc.live.send import UdpSink

    def no_such_host(*args, **kwargs):
        raise socket.gaierror(socket.EAI_NONAME, "Name or service not known")

    monkeypatch.setattr(socket, "getaddrinfo", no_such_host)
    with pytest.raises(DrumcError, match="cannot resolve the host of udp robot.local:9000"):
        UdpSink("robot.local:9000")


def _receiver(port, out, *extra):
    cmd = [
        sys.executable,
        "-m",
        "drumc.cli",
        "receive",
        "--udp",
        f"127.0.0.1:{port}",
        "-o",
        str(out),
        "--wait",
        "30",
        *extra,
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:  # until the receiver has bound its port
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                return proc
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("receiver did not start")


def test_play_and_receive_rebuild_the_built_controller_file(score, tmp_path):
    port = free_port()
    receiver = _receiver(port, tmp_path / "live.txt")
    play = drumc("play", score, "--from", "1:1", "--to", "1:3", "--udp", f"127.0.0.1:{port}")
    out, err = receiver.communicate(timeout=60)
    assert play.returncode == 0, play.stderr
    assert receiver.returncode == 0, err
    assert "0 lost, 0 damaged" in out and "send jitter p50" in play.stdout
    build = drumc(
        "build", score, "--from", "1:1", "--to", "1:3", "--only", "controller", "-o", tmp_path
    )
    assert build.returncode == 0
    assert (tmp_path / "live.txt").read_bytes() == (tmp_path / "short.controller.txt").read_bytes()


def test_ctrl_c_during_play_stops_both_ends_cleanly(tmp_path):
    score = tmp_path / "long.drum"
    score.write_text("tempo 120\n" + "".join(f"i {bar}:1 single\n" for bar in range(1, 9)))
    out = tmp_path / "out"
    out.mkdir()
    port = free_port()
    receiver = _receiver(port, out / "live.txt")
    play = subprocess.Popen(
        [sys.executable, "-m", "drumc.cli", "play", score, "--udp", f"127.0.0.1:{port}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert play.stdout.readline().startswith("long: ")  # compiled: the stream is starting
    time.sleep(1.0)
    play.send_signal(signal.SIGINT)
    p_out, p_err = play.communicate(timeout=30)
    r_out, r_err = receiver.communicate(timeout=30)
    assert play.returncode == 130, p_err
    assert "(interrupted)" in p_out and "Traceback" not in p_err
    assert receiver.returncode == 2 and "the sender was interrupted" in r_err
    assert not list(out.iterdir())  # no file, no temporary either


class _FakeDevice:
    """sounddevice.OutputStream at the boundary: pulls the callback as fast as it can."""

    latency = 0.0
    played: list = []

    def __init__(self, samplerate, channels, dtype, callback, finished_callback):
        self.callback, self.finished, self.rate = callback, finished_callback, samplerate
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while True:
            out = np.full((512, 1), np.nan, dtype=np.float32)
            try:
                self.callback(out, 512, None, None)
            except _FakeSd.CallbackStop:
                self.played.append(out[:, 0].copy())
                break
            self.played.append(out[:, 0].copy())
            time.sleep(512 / self.rate)  # the device's pace: real time
        self.finished()

    def start(self):
        self.thread.start()

    def abort(self):
        pass

    def close(self):
        pass


class _FakeSd:
    class PortAudioError(Exception):
        pass

    class CallbackStop(Exception):
        pass

    OutputStream = _FakeDevice
    devices: list = ["speakers"]

    @classmethod
    def query_devices(cls, kind=None):
        if not cls.devices:
            raise cls.PortAudioError("Error querying device -1")
        return {"name": cls.devices[0]}


def test_audio_plays_the_built_wav_after_the_lead(stream, monkeypatch):
    from drumc.live import sound
    from drumc.render.audio import render_onsets, stream_onsets

    monkeypatch.setitem(sys.modules, "sounddevice", _FakeSd)
    _FakeDevice.played = []
    options = {"audio_rate": 8000, "seed": 3, "snares": True}
    player = sound.player(stream, options)
    plan = schedule(1000, 0.2)
    player.start(plan)
    player.wait()
    player.close()
    assert player.underruns == 0
    played = np.concatenate(_FakeDevice.played)
    expected = render_onsets(*stream_onsets(stream, options), sample_rate=8000, seed=3)
    lead = np.argmax(played != 0) - np.argmax(expected != 0)
    assert 0.15 * 8000 < lead <= 0.26 * 8000  # silence until stream sample 0 is due
    np.testing.assert_array_equal(played[lead : lead + len(expected)], expected)
    assert not np.any(played[lead + len(expected) :])  # then silence: nothing lost


def test_audio_without_a_device_is_one_line(stream, monkeypatch):
    from drumc.live import sound

    monkeypatch.setitem(sys.modules, "sounddevice", _FakeSd)
    monkeypatch.setattr(_FakeSd, "devices", [])
    with pytest.raises(DrumcError, match="no sound output device"):
        sound.player(stream, {})


def test_play_audio_here_fails_or_plays_in_one_line(score):
    run = drumc("play", score, "--audio", "--to", "1:2")
    if run.returncode != 0:  # no extra, no PortAudio, or no device on this machine
        assert run.returncode == 2 and "Traceback" not in run.stderr
        assert run.stderr.strip().startswith("error: drumc play --audio")
        assert len(run.stderr.strip().splitlines()) == 1


def test_a_receiver_that_falls_behind_reports_the_loss(stream):
    """Frames arriving faster than the receiver reads overflow its socket buffer."""
    frames = _frames(stream, chunk=1)  # one datagram per sample: thousands at once
    end = Frame(
        KIND_END,
        len(frames),
        0,
        len(stream.angles),
        1000,
        info={
            "samples": len(stream.angles),
            "frames": len(frames) - 1,
            "sha256": "0" * 64,
            "interrupted": False,
        },
    )
    port = free_port()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # a receiver far behind
    sock.bind(("127.0.0.1", port))
    _send_raw(port, [framing.pack(f) for f in frames] + [framing.pack(end)] * 3)
    got = receive.collect(sock, wait=2, silence=0.3)
    sock.close()
    assert got.frames < len(frames) - 1  # the kernel dropped what did not fit
    assert any("samples missing" in p for p in receive.problems(got))


def test_a_chunk_after_its_due_time_is_late():
    got = receive.Reception()
    due = 1_000_000_000_000
    got.add(Frame(KIND_DATA, 1, due, 0, 1000, ELEMENT_INT, np.arange(3)), due + 5_000_000)
    got.add(Frame(KIND_DATA, 2, due + 3_000_000, 3, 1000, ELEMENT_INT, np.arange(3)), due)
    assert got.late_ms == [5.0] and got.slack_ms == -5.0
    got.add(Frame(KIND_DATA, 2, due + 3_000_000, 3, 1000, ELEMENT_INT, np.arange(3)), due)
    assert got.duplicates == 1
