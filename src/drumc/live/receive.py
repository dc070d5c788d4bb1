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

A kit's arms arrive on one port, told apart by the frames' arm byte
(``Session``): one ``Reception`` per arm, each checked as a stream of its own,
and the arms checked against each other — every index announced by the kit's
HELLOs, the HELLOs agreeing on the kit, every arm on one clock.  A stream whose
arms disagree is refused at once.  Every arm's file is written, all together,
only when every arm arrived whole.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DrumcError
from ..outputs import atomic_write, staged_files
from ..render.controller import COMMAND_DECIMALS
from ..render.text import rows
from . import framing
from .framing import ELEMENT_INT, KIND_END, KIND_HELLO, Frame, FrameError
from .pacing import NS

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


ARM_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")  # an arm's name in the orchestra
CLOCK_TOLERANCE_NS = 1000  # how far two arms' sample 0 may be apart and still share a clock


@dataclass
class Session:
    """What arrived on the port: one stream (every frame of arm index 0), or a kit's
    arms, by index.  ``refused`` says why the arms disagree (then collecting stops)."""

    arms: dict[int, Reception] = field(default_factory=dict)
    name: str | None = None  # a kit's name and its arms' names, as its HELLOs announce
    names: list[str] | None = None
    zero_ns: int | None = None  # a kit's clock: Unix time at which sample 0 is due
    corrupt: int = 0
    timed_out: bool = False
    refused: str | None = None

    @property
    def kit(self) -> bool:
        return self.names is not None

    @property
    def began(self) -> bool:
        return bool(self.corrupt) or any(got.sequences for got in self.arms.values())

    @property
    def done(self) -> bool:
        """Every arm ended (a single stream: its END), or the stream was refused."""
        if self.refused is not None:
            return True
        indices = range(len(self.names)) if self.names is not None else self.arms
        return bool(self.arms) and all(
            i in self.arms and self.arms[i].end is not None for i in indices
        )

    def add(self, frame: Frame, arrival_ns: int) -> None:
        why = self._disagreement(frame)
        if why is not None:
            self.refused = why
            return
        self.arms.setdefault(frame.arm, Reception()).add(frame, arrival_ns)

    def single(self) -> Reception:
        """The single stream (arm index 0), with the session's damaged frames and timeout."""
        got = self.arms.get(0, Reception())
        got.corrupt, got.timed_out = self.corrupt, self.timed_out
        return got

    def _disagreement(self, frame: Frame) -> str | None:
        """Why ``frame`` cannot belong with the frames before it (None: it can)."""
        if frame.kind == KIND_HELLO:
            why = self._announce(frame)
            if why is not None:
                return why
        if self.names is None:
            if frame.arm != 0:
                return f"frames of arm index {frame.arm}, but no HELLO announced a kit's arms"
            return None
        if frame.arm >= len(self.names):
            return (
                f"arm index {frame.arm} was never announced (the kit {self.name!r} has "
                f"{len(self.names)} arms: {', '.join(self.names)})"
            )
        arm = self.names[frame.arm]
        if frame.kind == KIND_END and (frame.info or {}).get("arm", arm) != arm:
            return f"the END of arm index {frame.arm} names another arm than {arm!r}"
        zero = frame.start_ns - frame.first * NS // max(frame.rate, 1)
        if self.zero_ns is None:
            self.zero_ns = zero
        elif abs(zero - self.zero_ns) > CLOCK_TOLERANCE_NS:
            apart = (zero - self.zero_ns) / 1e6
            return (
                f"arm {arm}'s sample 0 is due {apart:+.3f} ms from the other arms': not one clock"
            )
        return None

    def _announce(self, frame: Frame) -> str | None:
        """Take in a HELLO: a single stream's, or one arm's of a kit."""
        info = frame.info or {}
        if "arms" not in info:
            if self.names is not None or frame.arm != 0:
                return f"a single stream's HELLO at arm index {frame.arm}, amid a kit's arms"
            return None
        names, arm, name = info.get("arms"), info.get("arm"), info.get("name")
        if (
            not isinstance(names, list)
            or not 1 <= len(names) <= framing.MAX_ARMS
            or not all(isinstance(n, str) and ARM_NAME.fullmatch(n) for n in names)
            or len(set(names)) != len(names)
            or not isinstance(name, str)
        ):
            return f"the HELLO of arm index {frame.arm} does not list a kit's arms by name"
        if frame.arm >= len(names) or arm != names[frame.arm]:
            return (
                f"the HELLO of arm index {frame.arm} names arm {str(arm)[:40]!r}, not the "
                f"arm of that index among {', '.join(names)}"
            )
        if self.names is None:
            if self.arms.get(0) is not None and self.arms[0].hello is not None:
                return "a kit's HELLO after a single stream's"
            self.name, self.names = name, names
        elif (name, names) != (self.name, self.names):
            return (
                f"two kits on one port: {self.name!r} with arms {', '.join(self.names)}, "
                f"{name[:40]!r} with arms {', '.join(names)}"
            )
        return None


def collect_arms(sock: socket.socket, wait: float, silence: float) -> Session:
    """Frames from ``sock`` until every arm's END (a single stream: its END), ``wait`` s
    with none at all, ``silence`` s between, or a frame that does not fit the others."""
    session = Session()
    while not session.done:
        sock.settimeout(silence if session.began else wait)
        try:
            data = sock.recv(framing.MAX_DATAGRAM + 1)
        except TimeoutError:
            session.timed_out = True
            break
        arrival = time.time_ns()
        try:
            session.add(framing.unpack(data), arrival)
        except FrameError:
            session.corrupt += 1
    return session


def collect(sock: socket.socket, wait: float, silence: float) -> Reception:
    """Frames of one stream from ``sock`` until END, ``wait`` s with none at all, or
    ``silence`` s between (a kit's arms: ``collect_arms``)."""
    session = collect_arms(sock, wait, silence)
    if session.refused is not None or session.kit:
        raise DrumcError(f"not a single stream: {session.refused or 'a kit of arms'}")
    return session.single()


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


# A kit's arms ------------------------------------------------------------------------


def arm_receptions(session: Session) -> dict[str, Reception]:
    """A kit's arms by name, in index order (an arm nothing arrived of: empty)."""
    assert session.names is not None
    return {name: session.arms.get(i, Reception()) for i, name in enumerate(session.names)}


def kit_problems(session: Session) -> list[str]:
    """Why a kit's arms cannot all be rebuilt whole (empty: they can)."""
    if session.refused is not None:
        return [f"refused: {session.refused}"]
    if not session.began:
        return ["no frame arrived"]
    out: list[str] = []
    for name, got in arm_receptions(session).items():
        out.extend(f"arm {name}: {p}" for p in problems(got))
    if session.corrupt:
        out.append(f"{session.corrupt} damaged frame(s) (CRC32 or layout)")
    return out


def kit_summary(session: Session) -> str:
    """One line per arm, then one for the kit."""
    lines = []
    for name, got in arm_receptions(session).items():
        samples = sum(len(c) for c in got.chunks.values())
        slack = f"{got.slack_ms:.1f} ms" if got.chunks else "n/a"
        lines.append(
            f"received {session.name} arm {name}: {samples} samples in {got.frames} chunks; "
            f"{got.lost_frames()} lost, {got.duplicates} repeated, {len(got.late_ms)} late "
            f"(least slack {slack})"
        )
    chunks = sum(got.frames for got in session.arms.values())
    lines.append(
        f"received {session.name}: {chunks} chunks of {len(lines)} arms on one clock; "
        f"{session.corrupt} damaged"
    )
    return "\n".join(lines)


def kit_report(session: Session) -> dict:
    """The kit's reception as JSON data (``drumc receive --json``): each arm as ``report``
    has a single stream, without the damaged frames (which no arm can be told of)."""
    arms = {}
    for name, got in arm_receptions(session).items():
        entry = report(got)
        for key in ("name", "damaged"):
            entry.pop(key)
        arms[name] = entry
    return {
        "name": session.name,
        "arms": arms,
        "damaged": session.corrupt,
        "complete": not kit_problems(session),
        "problems": kit_problems(session),
    }


CONTROLLER_SUFFIX = ".controller.txt"


def file_name(name: str) -> str:
    """``name`` (a HELLO's) as a file name, or a DrumcError if it cannot be one."""
    if (
        not name
        or len(name) > 200
        or name.startswith(".")
        or any(c in name for c in "/\\\0")
        or not name.isprintable()
    ):
        raise DrumcError(f"the stream's name {name[:40]!r} is not a file name: give -o FILE")
    return name


def arm_paths(session: Session, output: str) -> dict[str, Path]:
    """Where each arm's file goes: ``DIR/NAME.ARM.controller.txt`` for a folder, else
    ``FILE`` with ``.ARM`` before its suffix (``live.txt`` → ``live.R.txt``)."""
    assert session.names is not None and session.name is not None
    if is_folder(output):
        folder, stem, suffix = Path(output), file_name(session.name), CONTROLLER_SUFFIX
    else:
        path = Path(output)
        folder, base = path.parent, path.name
        suffix = CONTROLLER_SUFFIX if base.endswith(CONTROLLER_SUFFIX) else path.suffix
        stem = base[: len(base) - len(suffix)] if suffix else base
    return {arm: folder / f"{stem}.{arm}{suffix}" for arm in session.names}


def is_folder(output: str) -> bool:
    """Whether ``-o`` names a folder: one that exists, or a path ending in a separator."""
    return os.path.isdir(output) or output.endswith(("/", os.sep))


def write_arms(session: Session, output: str) -> list[Path]:
    """Every arm's rebuilt controller file, each checked against its END's sha256, all
    published together (none if any fails)."""
    paths = arm_paths(session, output)
    texts = {}
    for name, got in arm_receptions(session).items():
        try:
            texts[name] = controller_text(got)
        except DrumcError as error:
            raise DrumcError(f"arm {name}: {error}") from None
    folder = next(iter(paths.values())).parent
    with staged_files(folder) as stage:
        for name, path in paths.items():
            stage(path).write_bytes(texts[name])
    return list(paths.values())
