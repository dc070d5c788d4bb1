"""`drumc play` of every arm of a kit on one clock, and `drumc receive` rebuilding every
arm's NAME.ARM.controller.txt: the frames' arm byte, one clock for every arm, the single
stream of `--arm` unchanged on the wire, and the receiver refusing arms that disagree."""

import dataclasses
import hashlib
import json
import re
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from cli_run import drumc
from kit_scores import groove
from test_live import _receiver, _send_raw, free_port

from drumc.errors import DrumcError
from drumc.live import framing, receive
from drumc.live.framing import ELEMENT_INT, KIND_DATA, KIND_END, KIND_HELLO, Frame
from drumc.live.pacing import NS, Schedule, schedule
from drumc.live.send import KitSender, Sender, UdpSink, kit_arms
from drumc.slicing import compile_slice, parse_position

SCORE = groove("{orchestra}")
PASSAGE = ("--from", "2:1", "--to", "2:4")
KIT_ORC = Path(__file__).parents[1] / "orchestra" / "kit.orc"


@pytest.fixture(scope="module")
def score(tmp_path_factory):
    path = tmp_path_factory.mktemp("livekit") / "groove.drum"
    path.write_text(SCORE.format(orchestra="kit"))
    return path


@pytest.fixture(scope="module")
def slow_pedal(tmp_path_factory):
    """The kit with its pedal's controller at 500 Hz: arms at two rates."""
    folder = tmp_path_factory.mktemp("pedal500")
    orc = KIT_ORC.read_text().replace("controller pedal rate=1000Hz", "controller pedal rate=500Hz")
    assert "rate=500Hz" in orc
    (folder / "kit500.orc").write_text(orc)
    path = folder / "groove.drum"
    path.write_text(SCORE.format(orchestra="kit500"))
    return path


def _passage(path):
    return compile_slice(path, parse_position(PASSAGE[1]), parse_position(PASSAGE[3]))


def _built(path, out: Path) -> dict[str, bytes]:
    """Every arm's NAME.ARM.controller.txt as `drumc build --only controller` writes it."""
    build = drumc("build", path, *PASSAGE, "--only", "controller", "-o", out)
    assert build.returncode == 0, build.stderr
    return {arm: (out / f"groove.{arm}.controller.txt").read_bytes() for arm in "RLK"}


class _Recorder:
    """A sink that keeps every datagram, with the monotonic time it was sent."""

    label = "recorder"

    def __init__(self, interrupt_at=None):
        self.sent: list[tuple[int, bytes]] = []
        self.interrupt_at = interrupt_at

    def encode(self, frame):
        return framing.pack(frame)

    def send_bytes(self, data):
        if len(self.sent) == self.interrupt_at:
            self.interrupt_at = None  # once: Ctrl-C, then the END frames go out
            raise KeyboardInterrupt
        self.sent.append((time.monotonic_ns(), data))

    def close(self):
        pass

    @property
    def frames(self):
        return [framing.unpack(d) for _, d in self.sent]


def _kit_send(compilation, sink, lookahead=0.0, chunk_ms=20):
    streams = {n: a.stream for n, a in compilation.arms.items()}
    chunks = {n: max(1, round(chunk_ms * s.rate / 1000)) for n, s in streams.items()}
    plan = schedule(1000, lookahead)
    names = list(streams)
    hellos = [{"name": "groove", "arm": n, "arms": names} for n in names]
    return plan, KitSender(kit_arms(streams, plan, chunks), [sink], False).run(hellos)


def test_the_arm_byte_is_at_offset_7():
    frame = Frame(KIND_DATA, 4, 123, 60, 500, ELEMENT_INT, np.array([1, 2]), arm=2)
    data = framing.pack(frame)
    assert struct.unpack_from("!4sBBBBIqQII", data) == (
        b"DRMC", 1, KIND_DATA, ord("i"), 2, 4, 123, 60, 500, 2
    )  # fmt: skip
    assert framing.unpack(data).arm == 2
    assert framing.pack(dataclasses.replace(frame, arm=0)) == _old_pack(
        dataclasses.replace(frame, arm=0)
    )


def test_play_and_receive_rebuild_every_arms_built_file(score, tmp_path):
    port = free_port()
    received = tmp_path / "received"
    received.mkdir()
    receiver = _receiver(port, received)  # an existing folder: NAME.ARM.controller.txt
    play = drumc("play", score, *PASSAGE, "--lookahead", "30", "--udp", f"127.0.0.1:{port}")
    out, err = receiver.communicate(timeout=60)
    assert play.returncode == 0, play.stderr
    assert receiver.returncode == 0, err
    for arm in "RLK":
        assert f"received groove arm {arm}: " in out and f"sent arm {arm}: " in play.stdout
    assert "0 lost, 0 repeated" in out and "0 damaged" in out
    assert "chunks of 3 arms on one clock to udp 127.0.0.1" in play.stdout
    assert "send jitter p50" in play.stdout
    built = _built(score, tmp_path / "built")
    assert len(set(built.values())) == 3  # three different streams: none can stand in for another
    for arm, data in built.items():
        assert (received / f"groove.{arm}.controller.txt").read_bytes() == data, arm


def test_arms_at_two_rates_rebuild_into_named_files(slow_pedal, tmp_path):
    """In process: a 500 Hz pedal beside 1 kHz hands, -o FILE gets .ARM before its suffix."""
    part = _passage(slow_pedal)
    assert [a.stream.rate for a in part.arms.values()] == [1000, 1000, 500]
    sock = receive.bind(f"127.0.0.1:{free_port()}")
    port = sock.getsockname()[1]
    result = {}
    thread = threading.Thread(
        target=lambda: result.update(s=receive.collect_arms(sock, wait=10, silence=2))
    )
    thread.start()
    sink = UdpSink(f"127.0.0.1:{port}")
    _, report = _kit_send(part, sink, lookahead=0.03)
    thread.join(30)
    sink.close()
    sock.close()
    session = result["s"]
    assert receive.kit_problems(session) == []
    assert [a.frames for a in report.arms] == [session.arms[i].frames for i in range(3)]
    pedal = [len(session.arms[2].chunks[first]) for first in sorted(session.arms[2].chunks)]
    assert set(pedal[:-1]) == {10} and 1 <= pedal[-1] <= 10  # 20 ms at 500 Hz
    paths = receive.write_arms(session, str(tmp_path / "live.txt"))
    assert [p.name for p in paths] == ["live.R.txt", "live.L.txt", "live.K.txt"]
    built = _built(slow_pedal, tmp_path / "built")
    for arm, data in built.items():
        assert (tmp_path / f"live.{arm}.txt").read_bytes() == data, arm


def test_sample_zero_of_every_arm_is_due_at_once(slow_pedal):
    sink = _Recorder()
    plan, report = _kit_send(_passage(slow_pedal), sink)
    frames = sink.frames
    assert report.frames == sum(f.kind == KIND_DATA for f in frames) > 0
    by_arm = {i: [f for f in frames if f.arm == i] for i in range(3)}
    for own in by_arm.values():
        data = [f for f in own if f.kind == KIND_DATA]
        n = len(data)
        assert [f.kind for f in own] == [KIND_HELLO] + [KIND_DATA] * n + [KIND_END] * 3
        # sequence numbers per arm: HELLO 0, DATA 1..n, END n + 1 (repeated)
        assert [f.sequence for f in own] == list(range(n + 2)) + [n + 1] * 2
        # sample 0 of every arm at the one instant, each later chunk at its own rate
        assert own[0].start_ns == data[0].start_ns == plan.unix_ns(0)
        for f in data:
            assert f.start_ns == plan.unix_ns(0) + f.first * NS // f.rate
    assert {f.rate for f in by_arm[2]} == {500} and {f.rate for f in by_arm[0]} == {1000}
    assert by_arm[2][1].first == 0 and len(by_arm[2][1].samples) == 10  # 20 ms at 500 Hz
    # one pacing loop: every arm's chunks in the order they are due, arm by arm on a tie
    data = [f for f in frames if f.kind == KIND_DATA]
    assert [(f.start_ns, f.arm) for f in data] == sorted((f.start_ns, f.arm) for f in data)
    assert [f.arm for f in data[:3]] == [0, 1, 2]
    # and sent when due: 20 ms apart in time as in their stamps
    sends = [t for (t, _), f in zip(sink.sent, frames, strict=True) if f.kind == KIND_DATA]
    span = (sends[-1] - sends[0]) / NS
    assert span == pytest.approx((data[-1].start_ns - data[0].start_ns) / NS, abs=0.1)


def test_every_arms_end_after_its_data(slow_pedal):
    sink = _Recorder()
    _kit_send(_passage(slow_pedal), sink)
    frames = sink.frames
    ends = [f for f in frames if f.kind == KIND_END]
    assert len(ends) == 3 * framing.END_REPEATS
    assert [f.arm for f in ends[:3]] == [0, 1, 2] and [f.info["arm"] for f in ends[:3]] == list(
        "RLK"
    )
    assert frames.index(ends[0]) > max(i for i, f in enumerate(frames) if f.kind == KIND_DATA)


def _old_pack(frame: Frame) -> bytes:
    """The framing as it was before kits: the header's byte 7 a pad byte (``x``)."""
    if frame.kind == KIND_DATA:
        payload = np.asarray(frame.samples).astype(">i4").tobytes()
        count = len(frame.samples)
    else:
        payload = json.dumps(frame.info, sort_keys=True, allow_nan=False).encode("ascii")
        count = len(payload)
    head = struct.pack(
        "!4sBBBxIqQII",
        b"DRMC",
        1,
        frame.kind,
        frame.element,
        frame.sequence,
        frame.start_ns,
        frame.first,
        frame.rate,
        count,
    )
    return head + payload + struct.pack("!I", zlib.crc32(head + payload))


def test_one_stream_is_framed_as_before(score):
    """Sender (one stream, as --arm and a one-stick score send it): the old bytes."""
    stream = _passage(score).arms["L"].stream
    sink = _Recorder()
    plan = Schedule(0, stream.rate, 0, 1_700_000_000 * NS)  # every deadline long past
    Sender(stream, [sink], plan, 20, realtime=False).run({"name": "groove", "joint": "x"})
    frames = sink.frames
    assert len(frames) > 3
    for (_, data), frame in zip(sink.sent, frames, strict=True):
        assert data[7] == 0 and frame.arm == 0
        assert data == _old_pack(frame)
    assert frames[0].info == {"name": "groove", "joint": "x"}
    assert "arm" not in frames[-1].info


def test_play_arm_sends_the_old_frames(score, tmp_path):
    """`drumc play --arm L` on the wire: every datagram the old layout, no kit keys."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.settimeout(60)
    datagrams: list[bytes] = []

    def listen():
        while True:
            try:
                data = sock.recv(70000)
            except OSError:
                return
            datagrams.append(data)
            if framing.unpack(data).kind == KIND_END:
                return

    thread = threading.Thread(target=listen)
    thread.start()
    play = drumc("play", score, *PASSAGE, "--arm", "L", "--lookahead", "30", "--udp",
                 f"127.0.0.1:{port}")  # fmt: skip
    thread.join(60)
    sock.close()
    assert play.returncode == 0, play.stderr
    frames = [framing.unpack(d) for d in datagrams]
    assert [f.kind for f in frames[:2]] == [KIND_HELLO, KIND_DATA] and frames[-1].kind == KIND_END
    assert [f.sequence for f in frames] == list(range(len(frames)))
    assert all(d[7] == 0 and d == _old_pack(f) for d, f in zip(datagrams, frames, strict=True))
    hello = frames[0].info
    assert hello["joint"] == "left_hand" and "arm" not in hello and "arms" not in hello
    assert "arm" not in frames[-1].info
    assert "sent arm" not in play.stdout and "to udp 127.0.0.1" in play.stdout


def _kit_frames(names=("R", "L"), samples=40, zero=10 * NS):
    """A whole kit stream by hand: per arm HELLO, two DATA chunks, END (sha256 right)."""
    out = []
    for i, arm in enumerate(names):
        hello = {"name": "groove", "arm": arm, "arms": list(names), "samples": samples}
        out.append(Frame(KIND_HELLO, 0, zero, 0, 1000, info=hello, arm=i))
        values = np.arange(samples) + 100 * i
        text = b"".join(f"{v}\n".encode() for v in values)
        for k, first in enumerate(range(0, samples, 20), start=1):
            chunk = values[first : first + 20]
            out.append(
                Frame(KIND_DATA, k, zero + first * 10**6, first, 1000, ELEMENT_INT, chunk, arm=i)
            )
        end = {
            "arm": arm,
            "samples": samples,
            "frames": 2,
            "sha256": hashlib.sha256(text).hexdigest(),
            "interrupted": False,
        }
        out.append(Frame(KIND_END, 3, zero + samples * 10**6, samples, 1000, info=end, arm=i))
    return out


def _session(frames) -> receive.Session:
    session = receive.Session()
    for f in frames:
        session.add(f, 0)
        if session.done:
            break
    return session


def test_a_hand_made_kit_stream_is_whole():
    session = _session(_kit_frames())
    assert session.done and session.kit and session.names == ["R", "L"]
    assert receive.kit_problems(session) == []
    assert receive.controller_text(session.arms[1]).startswith(b"100\n101\n")


def test_a_single_stream_collect_refuses_a_kit():
    sock = receive.bind(f"127.0.0.1:{free_port()}")
    _send_raw(sock.getsockname()[1], [framing.pack(f) for f in _kit_frames()])
    try:
        with pytest.raises(DrumcError, match="not a single stream: a kit of arms"):
            receive.collect(sock, wait=2, silence=0.5)
    finally:
        sock.close()


def _edit(frames, index, **changes):
    out = list(frames)
    out[index] = dataclasses.replace(out[index], **changes)
    return out


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        # a DATA frame of arm index 5 in a kit of two
        (lambda fs: _edit(fs, 2, arm=5), "arm index 5 was never announced"),
        # frames of arm 1 with no kit HELLO at all (a single stream's HELLO at 0)
        (
            lambda fs: [Frame(KIND_HELLO, 0, 0, 0, 1000, info={"name": "x"})] + fs[5:],
            "frames of arm index 1, but no HELLO announced a kit's arms",
        ),
        # the two arms' HELLOs list different kits
        (
            lambda fs: _edit(fs, 4, info={**fs[4].info, "arms": ["R", "L", "K"]}),
            "two kits on one port",
        ),
        # the HELLO at index 1 names arm R
        (lambda fs: _edit(fs, 4, info={**fs[4].info, "arm": "R"}), "names arm 'R'"),
        # arm L's sample 0 due 2 ms after arm R's
        (
            lambda fs: [
                f if f.arm == 0 else dataclasses.replace(f, start_ns=f.start_ns + 2 * 10**6)
                for f in fs
            ],
            r"arm L's sample 0 is due \+2.000 ms from the other arms': not one clock",
        ),
        # END of index 1 names arm R
        (lambda fs: _edit(fs, 7, info={**fs[7].info, "arm": "R"}), "names another arm"),
        # an arm's name that is no orchestra name (a path)
        (
            lambda fs: _edit(fs, 0, info={**fs[0].info, "arms": ["../R", "L"], "arm": "../R"}),
            "does not list a kit's arms by name",
        ),
    ],
)
def test_arms_that_disagree_are_refused(edit, message):
    session = _session(edit(_kit_frames()))
    assert session.refused is not None and session.done
    assert re.search(message, session.refused), session.refused
    assert receive.kit_problems(session) == [f"refused: {session.refused}"]


def test_bad_arm_index_is_refused_by_drumc_receive(tmp_path):
    port = free_port()
    receiver = _receiver(port, tmp_path / "live.txt", "--timeout", "5")
    frames = _edit(_kit_frames(), 2, arm=7)
    _send_raw(port, [framing.pack(f) for f in frames])
    out, err = receiver.communicate(timeout=30)
    assert receiver.returncode == 2 and "Traceback" not in err
    assert err.strip().splitlines()[-1] == (
        "error: stream refused, nothing written: arm index 7 was never announced "
        "(the kit 'groove' has 2 arms: R, L)"
    )
    assert not list(tmp_path.iterdir())


def test_a_lost_chunk_of_one_arm_is_reported_per_arm(tmp_path):
    frames = _kit_frames()
    del frames[6]  # arm L's second chunk
    session = _session(frames)
    assert receive.kit_problems(session) == [
        "arm L: 1 chunk(s) lost, 20 of 40 samples missing (20..40)"
    ]
    report = receive.kit_report(session)
    assert report["arms"]["L"]["lost"] == 1 and report["arms"]["R"]["lost"] == 0
    assert not report["complete"]


def test_kit_receive_names_each_arms_file(tmp_path):
    session = _session(_kit_frames())
    folder = tmp_path / "dir"
    folder.mkdir()
    paths = receive.arm_paths(session, str(folder))
    assert paths == {a: folder / f"groove.{a}.controller.txt" for a in "RL"}
    assert receive.arm_paths(session, str(tmp_path / "x.controller.txt"))["L"].name == (
        "x.L.controller.txt"
    )
    assert receive.arm_paths(session, str(tmp_path / "plain"))["R"].name == "plain.R"
    session.name = "../evil"
    with pytest.raises(DrumcError, match="not a file name"):
        receive.arm_paths(session, str(folder))


def test_osc_gives_each_arm_its_address():
    pytest.importorskip("pythonosc")
    from pythonosc.osc_bundle import OscBundle

    from drumc.live.osc import OscSink

    sink = OscSink(f"127.0.0.1:{free_port()}")
    sink.arms = ("R", "L", "K")
    due = 1_700_000_000_250_000_000
    frame = Frame(KIND_DATA, 5, due, 80, 500, ELEMENT_INT, np.array([7, -3]), arm=2)
    bundle = OscBundle(sink.encode(frame))
    hello = OscBundle(sink.encode(Frame(KIND_HELLO, 0, due, 0, 1000, info={"a": 1}, arm=1)))
    sink.close()
    assert bundle.timestamp == pytest.approx(1_700_000_000.25, abs=1e-6)
    (message,) = list(bundle)
    assert (message.address, message.params) == ("/drumc/K/chunk", [5, 80, 500, 7, -3])
    assert next(iter(hello)).address == "/drumc/L/hello"


def test_osc_without_python_osc_is_one_line(score, monkeypatch):
    from drumc.live import osc

    monkeypatch.setitem(sys.modules, "pythonosc", None)
    with pytest.raises(DrumcError, match=r"needs python-osc: pip install 'drumc\[live\]'"):
        osc.OscSink(f"127.0.0.1:{free_port()}")


def test_ctrl_c_during_kit_play_stops_both_ends_cleanly(tmp_path):
    score = tmp_path / "long.drum"
    body = "".join(f"i {bar}:1 single R\ni {bar}:3 single K\n" for bar in range(1, 7))
    score.write_text('orchestra "kit"\ntempo 120\nmeter 4/4\n' + body)
    out = tmp_path / "out"
    out.mkdir()
    port = free_port()
    receiver = _receiver(port, out)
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
    assert receiver.returncode == 2 and "Traceback" not in r_err
    for arm in "RLK":
        assert f"arm {arm}: the sender was interrupted after" in r_err
    assert not list(out.iterdir())  # no file, no temporary either


def test_interrupted_kit_send_ends_every_arm(score):
    sink = _Recorder(interrupt_at=3 + 4)  # after the HELLOs, during the second chunk group
    _, report = _kit_send(_passage(score), sink)
    assert report.interrupted
    ends = [f for f in sink.frames if f.kind == KIND_END]
    assert len(ends) == 3 * framing.END_REPEATS and all(f.info["interrupted"] for f in ends)
    sent = {a.name: a.frames for a in report.arms}
    assert sent == {"R": 2, "L": 1, "K": 1}
    assert {f.info["arm"]: f.info["frames"] for f in ends} == sent
