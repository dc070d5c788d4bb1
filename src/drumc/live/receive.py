"""``drumc receive --udp PORT -o FILE``: the reference receiver of ``drumc play --udp``.

It collects the frames of one stream, stops at the END frame (or after
``silence`` seconds without a frame, or ``wait`` seconds before the first),
and rebuilds the controller file from the commands: byte for byte the
``NAME.controller.txt`` that ``drumc build`` writes, which the END frame's
sha256 confirms.  It reports every frame lost (a gap in the sequence
numbers, or samples no frame covered), damaged (CRC32 or layout), repeated,
or late (arrived after its first sample was due, by the receiver's clock:
on two machines the clocks must be synchronised, e.g. by NTP or PTP).

The file is written (atomically) only when the stream is whole; a stream
with lost frames, cut short or interrupted by its sender is an error and
writes nothing.  Late frames are a warning: the file is still whole.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import socket
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import DrumcError
from ..outputs import atomic_write
from ..render.controller import COMMAND_DECIMALS
from ..render.text import rows
from . import framing
from .framing import ELEMENT_INT, KIND_END, KIND_HELLO, Frame, FrameError

RECEIVE_BUFFER = 4 << 20  # bytes of socket buffer: seconds of stream at any sane chunk size
WRITE_LINES = 1 << 16


def bind(address: str) -> socket.socket:
    """A UDP socket bound to ``PORT`` (all interfaces) or ``HOST:PORT``."""
    host, _, port = address.rpartition(":")
    host = host.strip("[]") or "0.0.0.0"
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise DrumcError(f"--udp {address[:60]!r} is not a port in 1..65535 (or HOST:PORT)")
    try:
        family = socket.getaddrinfo(host, int(port), type=socket.SOCK_DGRAM)[0][0]
    except socket.gaierror as error:
        raise DrumcError(f"cannot resolve {host!r}: {error.strerror}") from None
    sock = socket.socket(family, socket.SOCK_DGRAM)
    with contextlib.suppress(OSError):
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
    try:
        sock.bind((host, int(port)))
    except OSError as error:
        sock.close()
        why = "already in use" if error.errno == errno.EADDRINUSE else error.strerror
        raise DrumcError(f"cannot listen on UDP {host}:{port}: {why}") from None
    return sock


@dataclass
class Reception:
    """What arrived of one stream."""

    hello: dict | None = None
    end: dict | None = None
    chunks: dict[int, np.ndarray] = field(default_factory=dict)  # first sample → commands
    element: int = ELEMENT_INT
    sequences: set[int] = field(default_factory=set)
    corrupt: int = 0
    duplicates: int = 0
    late_ms: list[float] = field(default_factory=list)  # per late DATA frame
    slack_ms: float = float("inf")  # the smallest margin a DATA frame arrived with
    timed_out: bool = False

    @property
    def frames(self) -> int:
        return len(self.chunks)

    def lost_frames(self) -> int:
        """DATA frames sent (END says; else the highest sequence seen) that never arrived."""
        if self.end is not None:
            sent = int(self.end["frames"])
        else:
            sent = max(self.sequences - {0}, default=0)  # DATA frames are numbered from 1
        return max(0, sent - len(self.chunks))

    def add(self, frame: Frame, arrival_ns: int) -> None:
        if frame.kind == KIND_HELLO:
            self.hello = frame.info
        elif frame.kind == KIND_END:
            self.end = frame.info
        elif frame.sequence in self.sequences:
            self.duplicates += 1
            return
        else:
            assert frame.samples is not None
            self.chunks[frame.first] = frame.samples
            self.element = frame.element
            margin = (frame.start_ns - arrival_ns) / 1e6
            self.slack_ms = min(self.slack_ms, margin)
            if margin < 0:
                self.late_ms.append(-margin)
        self.sequences.add(frame.sequence)


def collect(sock: socket.socket, wait: float, silence: float) -> Reception:
    """Frames from ``sock`` until END, ``wait`` s with none at all, or ``silence`` s between."""
    got = Reception()
    while got.end is None:
        sock.settimeout(silence if got.sequences or got.corrupt else wait)
        try:
            data = sock.recv(framing.MAX_DATAGRAM + 1)
        except TimeoutError:
            got.timed_out = True
            break
        arrival = time.time_ns()
        try:
            got.add(framing.unpack(data), arrival)
        except FrameError:
            got.corrupt += 1
    return got


def missing_ranges(got: Reception, total: int) -> list[tuple[int, int]]:
    """[start, stop) sample ranges no received chunk covers."""
    gaps, at = [], 0
    for first in sorted(got.chunks):
        if first > at:
            gaps.append((at, first))
        at = max(at, first + len(got.chunks[first]))
    if at < total:
        gaps.append((at, total))
    return gaps


def expected_samples(got: Reception) -> int:
    """Samples of the whole stream: END's count, else HELLO's, else as far as chunks reach."""
    for info in (got.end, got.hello):
        if info and "samples" in info:
            return int(info["samples"])
    return max((f + len(c) for f, c in got.chunks.items()), default=0)


def problems(got: Reception) -> list[str]:
    """Why the stream cannot be rebuilt whole (empty: it can)."""
    if not got.sequences and not got.corrupt:
        return ["no frame arrived"]
    out = []
    if got.end is None:
        out.append("no end-of-stream frame (the sender stopped or the stream was cut short)")
    elif got.end.get("interrupted"):
        out.append(f"the sender was interrupted after {got.end['samples']} samples")
    total = expected_samples(got)
    gaps = missing_ranges(got, total)
    if gaps or got.lost_frames():
        shown = ", ".join(f"{a}..{b}" for a, b in gaps[:5]) + (" ..." if len(gaps) > 5 else "")
        missing = sum(b - a for a, b in gaps)
        frames = f"{got.lost_frames()} chunk(s) lost, " if got.lost_frames() else ""
        out.append(f"{frames}{missing} of {total} samples missing ({shown})")
    if got.corrupt:
        out.append(f"{got.corrupt} damaged frame(s) (CRC32 or layout)")
    return out


def controller_text(got: Reception) -> bytes:
    """The controller file the received chunks make, checked against the END frame's sha256."""
    decimals = 0 if got.element == ELEMENT_INT else COMMAND_DECIMALS
    digest, parts = hashlib.sha256(), []
    for first in sorted(got.chunks):
        text = rows([got.chunks[first].astype(np.int64 if decimals == 0 else float)], [decimals])
        digest.update(text)
        parts.append(text)
    if got.end is not None and digest.hexdigest() != got.end["sha256"]:
        raise DrumcError("the rebuilt controller file does not match the sender's sha256")
    return b"".join(parts)


def write(got: Reception, path) -> None:
    """``path`` atomically: the rebuilt controller file."""
    data = controller_text(got)
    with atomic_write(path, "wb") as handle:
        handle.write(data)


def summary(got: Reception) -> str:
    name = (got.hello or {}).get("name", "stream")
    samples = sum(len(c) for c in got.chunks.values())
    late = len(got.late_ms)
    slack = f"{got.slack_ms:.1f} ms" if got.chunks else "n/a"
    return (
        f"received {name}: {samples} samples in {got.frames} chunks; {got.lost_frames()} lost, "
        f"{got.corrupt} damaged, {got.duplicates} repeated, {late} late "
        f"(least slack {slack})"
    )


def report(got: Reception) -> dict:
    """The reception as JSON data (``drumc receive --json``)."""
    return {
        "name": (got.hello or {}).get("name"),
        "samples": sum(len(c) for c in got.chunks.values()),
        "chunks": got.frames,
        "lost": got.lost_frames(),
        "damaged": got.corrupt,
        "repeated": got.duplicates,
        "late": len(got.late_ms),
        "worst_late_ms": max(got.late_ms, default=0.0),
        "least_slack_ms": got.slack_ms if got.chunks else None,
        "complete": not problems(got),
        "problems": problems(got),
    }
