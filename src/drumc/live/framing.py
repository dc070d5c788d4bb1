"""The binary framing of ``drumc play --udp``: one UDP datagram per frame.

Every frame is a 36-byte header, a payload and a CRC32, all big-endian
(network order); docs/live.md lists the bytes.  Three kinds:

- HELLO (first): payload = the build manifest's values as JSON (rate,
  scaling, zero, direction, limits, samples, ...), plus the stream's chunk
  length and look-ahead;
- DATA: payload = ``count`` motor commands, int32 counts (``ELEMENT_INT``)
  or, for a controller that takes float commands, float64 (``ELEMENT_FLOAT``);
- END (last, sent ``END_REPEATS`` times): payload = JSON with the samples
  sent, the data frames sent, the sha256 of the controller file those
  commands make, and whether the sender was interrupted.

``sequence`` counts every frame from 0 (HELLO) on, so a gap is a lost frame;
``start_ns`` is when the frame's first sample is due (Unix time, ns, on the
sender's clock); ``first`` is that sample's index in the stream.

``arm`` (the byte at offset 7, once reserved) is the index of the stream in a kit's
arms: 0 for a single stream, whose frames are therefore the same bytes as before
there were kits.  A kit sends every arm's frames to one address, each arm with its
own sequence numbers; its HELLO names the arm and lists the kit's arms.
"""

from __future__ import annotations

import json
import struct
import zlib
from dataclasses import dataclass

import numpy as np

MAGIC = b"DRMC"
VERSION = 1
# magic version kind element arm seq start_ns first rate count; the arm byte is 0 for a
# single stream, where it was a pad byte (``!4sBBBxIqQII``): the same bytes.
HEADER = struct.Struct("!4sBBBBIqQII")
TRAILER = struct.Struct("!I")  # CRC32 (zlib) of every byte before it
KIND_HELLO, KIND_DATA, KIND_END = 0, 1, 2
ELEMENT_NONE, ELEMENT_INT, ELEMENT_FLOAT = 0, ord("i"), ord("d")
DTYPES: dict[int, np.dtype] = {ELEMENT_INT: np.dtype(">i4"), ELEMENT_FLOAT: np.dtype(">f8")}
MAX_DATAGRAM = 65507  # bytes: the largest UDP payload over IPv4
END_REPEATS = 3  # END is sent this often: one lost datagram must not leave a receiver waiting
INT32 = (-(2**31), 2**31 - 1)
MAX_ARMS = 256  # arm indices are one byte


class FrameError(ValueError):
    """A datagram that is not a valid frame (wrong magic, version, length or CRC)."""


@dataclass(frozen=True, slots=True)
class Frame:
    kind: int
    sequence: int
    start_ns: int
    first: int
    rate: int
    element: int = ELEMENT_NONE
    samples: np.ndarray | None = None  # DATA: (count,) commands
    info: dict | None = None  # HELLO and END: the JSON payload
    arm: int = 0  # the stream's index among a kit's arms (0: a single stream)

    @property
    def count(self) -> int:
        return 0 if self.samples is None else len(self.samples)


def _payload(frame: Frame) -> tuple[bytes, int]:
    """(payload bytes, header count): samples for DATA, JSON bytes otherwise."""
    if frame.kind == KIND_DATA:
        assert frame.samples is not None
        values = np.asarray(frame.samples)
        if frame.element == ELEMENT_INT and (values.min() < INT32[0] or values.max() > INT32[1]):
            raise OverflowError("a motor command does not fit in int32")
        return values.astype(DTYPES[frame.element]).tobytes(), len(values)
    data = json.dumps(frame.info or {}, sort_keys=True, allow_nan=False).encode("ascii")
    return data, len(data)


def pack(frame: Frame) -> bytes:
    """The datagram of ``frame``: header, payload, CRC32."""
    payload, count = _payload(frame)
    head = HEADER.pack(
        MAGIC,
        VERSION,
        frame.kind,
        frame.element,
        frame.arm,
        frame.sequence,
        frame.start_ns,
        frame.first,
        frame.rate,
        count,
    )
    body = head + payload
    return body + TRAILER.pack(zlib.crc32(body))


def unpack(datagram: bytes) -> Frame:
    """The frame in ``datagram``; FrameError if it is damaged or not a drumc frame."""
    if len(datagram) < HEADER.size + TRAILER.size:
        raise FrameError(f"{len(datagram)} bytes is shorter than any frame")
    body, (crc,) = datagram[: -TRAILER.size], TRAILER.unpack(datagram[-TRAILER.size :])
    if zlib.crc32(body) != crc:
        raise FrameError("CRC32 mismatch")
    magic, version, kind, element, arm, seq, start_ns, first, rate, count = HEADER.unpack_from(body)
    if magic != MAGIC or version != VERSION:
        raise FrameError(f"not a drumc frame of version {VERSION}")
    payload = body[HEADER.size :]
    if kind == KIND_DATA:
        if element not in DTYPES or len(payload) != count * DTYPES[element].itemsize:
            raise FrameError("payload length does not match the sample count")
        samples = np.frombuffer(payload, dtype=DTYPES[element])
        return Frame(kind, seq, start_ns, first, rate, element, samples=samples, arm=arm)
    if kind not in (KIND_HELLO, KIND_END) or len(payload) != count:
        raise FrameError(f"unknown frame kind {kind} or bad payload length")
    try:
        info = json.loads(payload)
    except ValueError:
        raise FrameError("a HELLO or END payload that is not JSON") from None
    if not isinstance(info, dict):
        raise FrameError("a HELLO or END payload that is not a JSON object")
    return Frame(kind, seq, start_ns, first, rate, info=info, arm=arm)


def max_chunk_samples(element: int) -> int:
    """The most samples one DATA frame can carry in a UDP datagram."""
    return (MAX_DATAGRAM - HEADER.size - TRAILER.size) // DTYPES[element].itemsize
