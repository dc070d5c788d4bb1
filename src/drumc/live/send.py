"""``drumc play``: the controller stream sent in real time, chunk by chunk.

The commands are exactly those of ``NAME.controller.txt`` (same scaling,
same rounding toward the safe side at the limits), cut into chunks of
``chunk`` samples.  Chunk k is sent ``lookahead`` before its first sample is
due, paced by :mod:`drumc.live.pacing`, to every sink at once: UDP frames
(:mod:`drumc.live.framing`), OSC bundles time-tagged with the due time.
Ctrl-C stops at the next chunk and still sends the END frame, marked
``interrupted``, so a receiver stops at once instead of waiting for a timeout.

A kit's arms go out together (``KitSender``): one pacing loop sends every arm's
chunks in the order they are due, each arm's frames with its index in the arm
byte and its own sequence numbers; sample 0 of every arm is due at one instant.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import hashlib
import heapq
import itertools
import socket
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..errors import DrumcError
from ..render.controller import COMMAND_DECIMALS, commands
from ..render.text import rows
from ..sources import gc_paused
from ..stream import MotorStream, written
from . import framing
from .framing import ELEMENT_FLOAT, ELEMENT_INT, KIND_DATA, KIND_END, KIND_HELLO, Frame
from .pacing import Jitter, Schedule, jitter, realtime, wait_until


def command_chunks(stream: MotorStream, size: int) -> Iterator[tuple[int, np.ndarray]]:
    """(first sample, (m,) commands) of ``stream`` in chunks of ``size`` samples, as the
    controller file has them (its angles as written, rounded inside the envelope)."""
    controller, envelope = stream.controller, stream.envelope
    for block in stream.blocks(size):
        # The rounding is element-wise, so a chunk's commands are the file's lines.
        yield block.start, commands(written(block.angles, envelope), controller, envelope)


class Sink(Protocol):
    """A destination of the stream: ``encode`` a frame ahead of time, ``send_bytes`` it
    when it is due."""

    label: str

    def encode(self, frame: Frame) -> bytes: ...

    def send_bytes(self, data: bytes) -> None: ...

    def close(self) -> None: ...


def parse_address(text: str, what: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[::1]:PORT`` for IPv6) → (host, port), the port checked."""
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise DrumcError(f"{what} {text[:60]!r} is not HOST:PORT with a port in 1..65535")
    return host, int(port)


class UdpSocket:
    """A connected UDP socket whose failures are one-line drumc errors naming the peer."""

    def __init__(self, address: str, what: str):
        host, port = parse_address(address, what)
        self.label = f"{what.lstrip('-')} {host}:{port}"
        try:
            family, kind, proto, _, peer = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
        except socket.gaierror as error:
            raise DrumcError(f"cannot resolve the host of {self.label}: {error.strerror}") from None
        self.sock = socket.socket(family, kind, proto)
        try:
            self.sock.connect(peer)
        except OSError as error:
            self.sock.close()
            raise DrumcError(f"cannot reach {self.label}: {error.strerror or error}") from None

    def send_bytes(self, data: bytes) -> None:
        try:
            self.sock.send(data)
        except ConnectionRefusedError:
            raise DrumcError(
                f"nothing receives at {self.label} (the host refused the datagrams)",
                hint="start the receiver first (drumc receive --udp PORT -o FILE)",
            ) from None
        except OSError as error:
            if error.errno == errno.EMSGSIZE:
                raise DrumcError(f"a frame is too large for {self.label}") from None
            raise DrumcError(f"cannot send to {self.label}: {error.strerror or error}") from None

    def close(self) -> None:
        self.sock.close()


class UdpSink(UdpSocket):
    """``--udp HOST:PORT``: every frame as one datagram (docs/live.md)."""

    def __init__(self, address: str):
        super().__init__(address, "--udp")

    def encode(self, frame: Frame) -> bytes:
        return framing.pack(frame)


@dataclass(frozen=True)
class ArmSent:
    """What one arm of a kit sent."""

    name: str
    samples: int
    frames: int
    rate: int


@dataclass(frozen=True)
class PlayReport:
    samples: int
    frames: int
    jitter: Jitter
    interrupted: bool
    sinks: tuple[str, ...] = field(default=())
    arms: tuple[ArmSent, ...] = field(default=())  # a kit's arms; empty for a single stream

    def summary(self) -> str:
        cut = " (interrupted)" if self.interrupted else ""
        to = ", ".join(self.sinks)
        if not self.arms:
            return f"sent {self.frames} chunks, {self.samples} samples to {to}{cut}; " + (
                self.jitter.summary()
            )
        lines = [
            f"sent arm {a.name}: {a.frames} chunks, {a.samples} samples at {a.rate} Hz"
            for a in self.arms
        ]
        lines.append(
            f"sent {self.frames} chunks of {len(self.arms)} arms on one clock to {to}{cut}; "
            f"{self.jitter.summary()}"
        )
        return "\n".join(lines)


def element_of(stream: MotorStream) -> int:
    return ELEMENT_INT if stream.controller.integer else ELEMENT_FLOAT


@dataclass(eq=False)
class Arm:
    """One stream of a send and what has gone out of it.

    ``plan`` is the stream's own schedule (its rate); the arms of a kit share its
    ``zero_ns``, so sample 0 of every arm is due at the same instant.  ``index`` is the
    frames' arm byte, ``name`` the arm's name ("" for a single stream)."""

    stream: MotorStream
    plan: Schedule
    chunk: int
    index: int = 0
    name: str = ""
    element: int = field(init=False)
    digest: hashlib._Hash = field(init=False, default_factory=hashlib.sha256)
    sent: int = 0  # samples sent so far
    frames: int = 0  # DATA frames sent so far

    def __post_init__(self) -> None:
        self.element = element_of(self.stream)

    @property
    def decimals(self) -> int:
        """Decimals of the controller file's commands (0: integer counts)."""
        return 0 if self.element == ELEMENT_INT else COMMAND_DECIMALS

    def frame(self, kind: int, sequence: int, first: int, samples=None, info=None) -> Frame:
        element = self.element if kind == KIND_DATA else framing.ELEMENT_NONE
        start = self.plan.unix_ns(first)
        rate = self.stream.rate
        return Frame(kind, sequence, start, first, rate, element, samples, info, self.index)

    def data(self, first: int, values: np.ndarray) -> Frame:
        """The next DATA frame: ``values`` from sample ``first`` on."""
        return self.frame(KIND_DATA, self.frames + 1, first, samples=values)

    def chunks(self) -> Iterator[tuple[int, int, np.ndarray, Arm]]:
        """(send time, first sample, commands, self) of every chunk, in order."""
        for first, values in command_chunks(self.stream, self.chunk):
            yield self.plan.send_ns(first), first, values, self

    def end(self, interrupted: bool) -> Frame:
        info = {
            "samples": self.sent,
            "frames": self.frames,
            "sha256": self.digest.hexdigest(),
            "interrupted": interrupted,
        }
        if self.name:
            info["arm"] = self.name
        return self.frame(KIND_END, self.frames + 1, self.sent, info=info)

    def report(self) -> ArmSent:
        return ArmSent(self.name, self.sent, self.frames, self.stream.rate)


class KitSender:
    """Sends the streams of ``arms`` to ``sinks`` on one clock; ``run`` returns the report.

    Every arm's chunks come from one pacing loop, merged in the order of their send
    times (an arm's index breaks a tie), so the arms cannot drift apart: a chunk late
    by a scheduler tick delays those after it, of every arm, by no more than that."""

    def __init__(self, arms: list[Arm], sinks: list[Sink], realtime: bool = True):
        if not arms or len(arms) > framing.MAX_ARMS:
            raise ValueError(f"{len(arms)} streams: a send holds 1 to {framing.MAX_ARMS}")
        self.arms, self.sinks = arms, sinks
        self.realtime = realtime  # ask for SCHED_FIFO while sending (pacing.realtime)
        self.late: list[int] = []

    def _encode(self, frame: Frame) -> list[bytes]:
        return [sink.encode(frame) for sink in self.sinks]

    def _send(self, datagrams: list, due_ns: int | None = None) -> None:
        if due_ns is not None:
            self.late.append(max(0, wait_until(due_ns) - due_ns))
        for sink, data in zip(self.sinks, datagrams, strict=True):
            sink.send_bytes(data)

    def run(self, hellos: list[dict]) -> PlayReport:
        """Send every arm's HELLO (``hellos``, in the arms' order), their chunks, their END."""
        for arm, hello in zip(self.arms, hellos, strict=True):
            self._send(self._encode(arm.frame(KIND_HELLO, 0, 0, info=hello)), None)
        interrupted, stopped = False, None
        try:
            # A collection mid-stream would delay a chunk by milliseconds.
            with gc_paused(), realtime(self.realtime):
                self._data()
        except (KeyboardInterrupt, SystemExit) as signal:
            # Ctrl-C, or SIGTERM unwinding (drumc.cli): END still tells the receiver.
            interrupted, stopped = True, signal
        ends = [self._encode(arm.end(interrupted)) for arm in self.arms]
        for _ in range(framing.END_REPEATS):  # the repeats share one sequence number
            for datagrams in ends:
                # A receiver that stopped at the first END refuses the repeats: not an error.
                with contextlib.suppress(DrumcError):
                    self._send(datagrams)
        if isinstance(stopped, SystemExit):
            raise stopped
        labels = tuple(s.label for s in self.sinks)
        samples, frames = sum(a.sent for a in self.arms), sum(a.frames for a in self.arms)
        arms = tuple(a.report() for a in self.arms if a.name)
        return PlayReport(samples, frames, jitter(self.late), interrupted, labels, arms)

    def _data(self) -> None:
        # heapq.merge is stable: chunks due at the same instant come in the arms' order.
        # Each such group is encoded before its send time and sent back to back; an arm's
        # send times strictly increase, so a group holds at most one chunk of each arm.
        merged = heapq.merge(*(arm.chunks() for arm in self.arms), key=lambda c: c[0])
        for send_ns, group in itertools.groupby(merged, key=lambda c: c[0]):
            ready = [
                (
                    arm,
                    first,
                    values,
                    self._encode(arm.frame(KIND_DATA, arm.frames + 1, first, values)),
                )
                for _, first, values, arm in group
            ]
            # The file's lines too, before the send time: after a send only the counting.
            lines = [rows([values], [arm.decimals]) for arm, _, values, _ in ready]
            for (arm, first, values, datagrams), text in zip(ready, lines, strict=True):
                self._send(datagrams, send_ns)
                arm.frames += 1
                arm.sent = first + len(values)
                arm.digest.update(text)


class Sender:
    """Sends one stream to ``sinks`` on ``plan``; ``run`` returns the report.  Its frames
    carry arm index 0: the single-stream framing."""

    def __init__(
        self,
        stream: MotorStream,
        sinks: list[Sink],
        plan: Schedule,
        chunk: int,
        realtime: bool = True,
    ):
        self.sending = KitSender([Arm(stream, plan, chunk)], sinks, realtime)

    def run(self, hello: dict) -> PlayReport:
        return self.sending.run([hello])


def kit_arms(streams: dict[str, MotorStream], plan: Schedule, chunks: dict[str, int]) -> list[Arm]:
    """The arms of a kit send: stream ``i`` of ``streams`` as arm index ``i``, on ``plan``'s
    clock at its own rate."""
    return [
        Arm(stream, dataclasses.replace(plan, rate=stream.rate), chunks[name], index, name)
        for index, (name, stream) in enumerate(streams.items())
    ]


def close_all(sinks: list[Sink]) -> None:
    for sink in sinks:
        with contextlib.suppress(OSError):
            sink.close()
