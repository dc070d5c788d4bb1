"""``drumc play``: the controller stream sent in real time, chunk by chunk.

The commands are exactly those of ``NAME.controller.txt`` (same scaling,
same rounding toward the safe side at the limits), cut into chunks of
``chunk`` samples.  Chunk k is sent ``lookahead`` before its first sample is
due, paced by :mod:`drumc.live.pacing`, to every sink at once: UDP frames
(:mod:`drumc.live.framing`), OSC bundles time-tagged with the due time.
Ctrl-C stops at the next chunk and still sends the END frame, marked
``interrupted``, so a receiver stops at once instead of waiting for a timeout.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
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
class PlayReport:
    samples: int
    frames: int
    jitter: Jitter
    interrupted: bool
    sinks: tuple[str, ...] = field(default=())

    def summary(self) -> str:
        cut = " (interrupted)" if self.interrupted else ""
        return (
            f"sent {self.frames} chunks, {self.samples} samples to {', '.join(self.sinks)}"
            f"{cut}; {self.jitter.summary()}"
        )


def element_of(stream: MotorStream) -> int:
    return ELEMENT_INT if stream.controller.integer else ELEMENT_FLOAT


class Sender:
    """Sends one stream to ``sinks`` on ``plan``; ``run`` returns the report."""

    def __init__(
        self,
        stream: MotorStream,
        sinks: list[Sink],
        plan: Schedule,
        chunk: int,
        realtime: bool = True,
    ):
        self.stream, self.sinks, self.plan, self.chunk = stream, sinks, plan, chunk
        self.realtime = realtime  # ask for SCHED_FIFO while sending (pacing.realtime)
        self.element = element_of(stream)
        self.digest = hashlib.sha256()
        self.late: list[int] = []
        self.sent = 0  # samples sent so far
        self.frames = 0  # DATA frames sent so far

    def _frame(self, kind: int, sequence: int, first: int, samples=None, info=None) -> list:
        element = self.element if kind == KIND_DATA else framing.ELEMENT_NONE
        frame = Frame(
            kind,
            sequence,
            self.plan.unix_ns(first),
            first,
            self.stream.rate,
            element,
            samples,
            info,
        )
        return [sink.encode(frame) for sink in self.sinks]

    def _send(self, datagrams: list, due_ns: int | None = None) -> None:
        if due_ns is not None:
            self.late.append(max(0, wait_until(due_ns) - due_ns))
        for sink, data in zip(self.sinks, datagrams, strict=True):
            sink.send_bytes(data)

    def run(self, hello: dict) -> PlayReport:
        self._send(self._frame(KIND_HELLO, 0, 0, info=hello), None)
        interrupted, stopped = False, None
        try:
            # A collection mid-stream would delay a chunk by milliseconds.
            with gc_paused(), realtime(self.realtime):
                self._data()
        except (KeyboardInterrupt, SystemExit) as signal:
            # Ctrl-C, or SIGTERM unwinding (drumc.cli): END still tells the receiver.
            interrupted, stopped = True, signal
        end = {
            "samples": self.sent,
            "frames": self.frames,
            "sha256": self.digest.hexdigest(),
            "interrupted": interrupted,
        }
        datagrams = self._frame(KIND_END, self.frames + 1, self.sent, info=end)
        for _ in range(framing.END_REPEATS):  # the repeats share one sequence number
            # A receiver that stopped at the first END refuses the repeats: not an error.
            with contextlib.suppress(DrumcError):
                self._send(datagrams)
        if isinstance(stopped, SystemExit):
            raise stopped
        labels = tuple(s.label for s in self.sinks)
        return PlayReport(self.sent, self.frames, jitter(self.late), interrupted, labels)

    def _data(self) -> None:
        decimals = 0 if self.element == ELEMENT_INT else COMMAND_DECIMALS
        for first, values in command_chunks(self.stream, self.chunk):
            datagrams = self._frame(KIND_DATA, self.frames + 1, first, samples=values)
            self._send(datagrams, self.plan.send_ns(first))
            self.frames += 1
            self.sent = first + len(values)
            self.digest.update(rows([values], [decimals]))


def close_all(sinks: list[Sink]) -> None:
    for sink in sinks:
        with contextlib.suppress(OSError):
            sink.close()
