"""The compiler's product: the motor-angle stream and what happens in it.

A stream is read in *blocks*: ``MotorStream.blocks()`` yields the samples
``BLOCK`` at a time, so verifying and rendering a four-hour piece holds a few
blocks in memory, never the whole array.  The samples behind a stream are a
:class:`Samples` source: whole arrays (:class:`ArraySamples`, for streams
built by hand) or the assembler's plan (:class:`PieceSamples`: which phrase,
preparation curve or held angle fills each stretch of samples), which
produces any block on demand from the realized phrases it shares.
``MotorStream.angles`` and ``.grip`` still give whole arrays, for the tools
that need them (preview, fit, a plot of a window); the build never asks.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol, overload

import numpy as np

from .controller import Controller
from .errors import Span
from .timing import TempoMap

MarkerKind = Literal["note", "rest", "prep"]

ANGLE_DECIMALS = 9  # rad, in every text output: far below an encoder count and the solver's error
BLOCK = 1 << 16  # samples per block: 0.5 MB per float channel, whatever the piece's length


@dataclass(frozen=True, slots=True)
class Onset:
    """One impact on the drumhead.

    ``rebound`` is the speed the stick leaves the head with in the stroke's
    own physics (c·speed for a plain bounce, speed/c for a reversed one, 0 if
    it came to rest), None when unknown; ``restitution`` is the head's c.
    """

    time: float  # s from the start of the stream, sub-sample precision
    speed: float  # rad/s, positive
    note: int  # index of the note that produced it
    stroke: str
    span: Span | None = field(default=None, compare=False)
    rebound: float | None = None  # rad/s, positive
    restitution: float = 1.0
    # A kit's impact: the arm, the drum and that drum's head angle under the arm
    # (rad); None for a single-stick stream, whose head is ``MotorStream.head``.
    arm: str | None = None
    drum: str | None = None
    head: float | None = None


@dataclass(frozen=True, slots=True)
class Marker:
    """Start of a note, rest or inserted preparation."""

    time: float
    label: str
    kind: MarkerKind
    note: int | None = None
    span: Span | None = field(default=None, compare=False)


# Who made an impact: (stroke, span, arm, drum, head), one per note.
Owner = tuple[str, "Span | None", "str | None", "str | None", "float | None"]


class Onsets(Sequence[Onset]):
    """The impacts of a stream as columns, read as a sequence of :class:`Onset`.

    A four-hour piece has some 150 000 impacts: as objects they would cost
    ~25 MB, as columns ~6 MB.  ``times``, ``speeds`` … are the (k,) columns;
    indexing or iterating builds :class:`Onset` objects on demand.  ``owners``
    holds one (stroke, span, arm, drum, head) per note; ``owner`` (k,) indexes it.
    """

    __slots__ = ("times", "speeds", "notes", "rebounds", "restitutions", "owner", "owners")

    def __init__(self, times, speeds, notes, rebounds, restitutions, owner, owners):
        self.times = np.asarray(times, dtype=float)
        self.speeds = np.asarray(speeds, dtype=float)
        self.notes = np.asarray(notes, dtype=np.int64)
        self.rebounds = np.asarray(rebounds, dtype=float)  # NaN: unknown
        self.restitutions = np.asarray(restitutions, dtype=float)
        self.owner = np.asarray(owner, dtype=np.int64)
        self.owners: tuple[Owner, ...] = tuple(owners)

    @classmethod
    def of(cls, onsets: Sequence[Onset]) -> Onsets:
        """Columns of any sequence of Onset objects (an Onsets is returned as it is)."""
        if isinstance(onsets, Onsets):
            return onsets
        owners: dict[tuple, int] = {}
        ids = [
            owners.setdefault((o.stroke, o.span, o.arm, o.drum, o.head), len(owners))
            for o in onsets
        ]
        return cls(
            [o.time for o in onsets],
            [o.speed for o in onsets],
            [o.note for o in onsets],
            [math.nan if o.rebound is None else o.rebound for o in onsets],
            [o.restitution for o in onsets],
            ids,
            owners,
        )

    def __len__(self) -> int:
        return len(self.times)

    @overload
    def __getitem__(self, i: int) -> Onset: ...
    @overload
    def __getitem__(self, i: slice) -> Onsets: ...
    def __getitem__(self, i):
        if isinstance(i, slice):
            return self.select(np.arange(len(self))[i])
        stroke, span, arm, drum, head = self.owners[self.owner[i]]
        rebound = float(self.rebounds[i])
        return Onset(
            float(self.times[i]),
            float(self.speeds[i]),
            int(self.notes[i]),
            stroke,
            span,
            None if math.isnan(rebound) else rebound,
            float(self.restitutions[i]),
            arm,
            drum,
            head,
        )

    def __iter__(self) -> Iterator[Onset]:
        for i in range(len(self)):
            yield self[i]

    def __eq__(self, other) -> bool:
        return isinstance(other, Sequence) and list(self) == list(other)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Onsets({len(self)} impacts)"

    def select(self, index) -> Onsets:
        """The onsets at ``index`` (a (m,) int array or a boolean mask), as columns."""
        return Onsets(
            self.times[index],
            self.speeds[index],
            self.notes[index],
            self.rebounds[index],
            self.restitutions[index],
            self.owner[index],
            self.owners,
        )

    def strokes(self) -> list[str]:
        """The stroke name of every onset, in order."""
        names = [owner[0] for owner in self.owners]
        return [names[i] for i in self.owner.tolist()]

    def heads(self, default: float) -> np.ndarray:
        """(k,) rad: each impact's head angle (a kit's drum), ``default`` where it has none."""
        per_owner = np.array([default if o[4] is None else o[4] for o in self.owners] or [0.0])
        return per_owner[self.owner] if len(self) else np.zeros(0)


class Samples(Protocol):
    """Where a stream's samples come from: any stretch of them on demand."""

    @property
    def length(self) -> int: ...

    def angles(self, start: int, stop: int) -> np.ndarray:
        """(stop − start,) rad, a new array."""
        ...

    def grip(self, start: int, stop: int) -> np.ndarray | None:
        """(stop − start,) m/s², a new array; None if the stream carries no grip."""
        ...

    def take(self, index: np.ndarray) -> np.ndarray:
        """The angles at the sample indices ``index`` (m,), each in 0..length − 1."""
        ...


@dataclass(frozen=True, eq=False)
class ArraySamples:
    """Samples held as whole arrays (a stream built by hand, a stroke)."""

    values: np.ndarray
    grip_values: np.ndarray | None = None

    @property
    def length(self) -> int:
        return len(self.values)

    def angles(self, start: int, stop: int) -> np.ndarray:
        return np.array(self.values[start:stop], dtype=float)

    def grip(self, start: int, stop: int) -> np.ndarray | None:
        if self.grip_values is None:
            return None
        return np.array(self.grip_values[start:stop], dtype=float)

    def take(self, index: np.ndarray) -> np.ndarray:
        return np.asarray(self.values, dtype=float)[index]


@dataclass(frozen=True, eq=False)
class PieceSamples:
    """The assembler's plan: consecutive pieces, each a held angle or a shared sample array.

    starts: (p,) first sample of each piece, increasing from 0; piece i ends
    where piece i + 1 starts (the last at ``length``).  ``values[i]`` is a
    float (held) or an array whose first samples fill the piece; ``grips[i]``
    likewise for the grip (None: no thumb force).  A sample within
    ``roundoff`` below ``floor`` reads as ``floor`` (float round-off of a
    stick resting on the head, which no written sample may go below).
    """

    starts: np.ndarray
    values: tuple[np.ndarray | float, ...]
    grips: tuple[np.ndarray | None, ...]
    length: int
    floor: float
    roundoff: float

    def _fill(self, start: int, stop: int, source: tuple) -> np.ndarray:
        out = np.zeros(stop - start)
        first = max(0, int(np.searchsorted(self.starts, start, side="right")) - 1)
        last = int(np.searchsorted(self.starts, stop, side="left"))
        # The block's piece bounds as Python ints, in one call: a block holds thousands
        # of pieces, and a numpy scalar per bound cost more than the copies themselves.
        bounds = self.starts[first : last + 1].tolist()
        if len(bounds) == last - first:
            bounds.append(self.length)
        skip = start - bounds[0]  # samples of the first piece before the block
        bounds[0], bounds[-1] = start, min(bounds[-1], stop)
        for piece, lo, hi in zip(source[first:last], bounds[:-1], bounds[1:], strict=True):
            if piece is not None and lo < hi:
                if isinstance(piece, float):
                    out[lo - start : hi - start] = piece
                else:
                    out[lo - start : hi - start] = piece[skip : skip + hi - lo]
            skip = 0
        return out

    def angles(self, start: int, stop: int) -> np.ndarray:
        out = self._fill(start, stop, self.values)
        if math.isfinite(self.floor):
            out[(out < self.floor) & (out >= self.floor - self.roundoff)] = self.floor
        return out

    def grip(self, start: int, stop: int) -> np.ndarray | None:
        return self._fill(start, stop, self.grips)

    def take(self, index: np.ndarray) -> np.ndarray:
        index = np.asarray(index, dtype=np.int64)
        piece = np.searchsorted(self.starts, index, side="right") - 1
        offset = index - self.starts[piece]
        touched, inverse = np.unique(piece, return_inverse=True)
        # Pieces share arrays (every note of one stroke reads its phrase's): one gather
        # per distinct array, not one per piece.  -1: a held angle.
        source_of = np.full(len(touched), -1, dtype=np.int64)
        held = np.zeros(len(touched))
        arrays: list[np.ndarray] = []
        seen: dict[int, int] = {}
        for j, i in enumerate(touched.tolist()):
            source = self.values[i]
            if isinstance(source, float):
                held[j] = source
            else:
                k = source_of[j] = seen.setdefault(id(source), len(arrays))
                if k == len(arrays):
                    arrays.append(np.asarray(source))
        code = source_of[inverse.reshape(-1)]
        out = held[inverse.reshape(-1)]
        order = np.argsort(code, kind="stable")
        cuts = np.searchsorted(code[order], np.arange(len(arrays) + 1))
        for k, values in enumerate(arrays):
            at = order[cuts[k] : cuts[k + 1]]
            out[at] = values[offset[at]]
        if math.isfinite(self.floor):
            out[(out < self.floor) & (out >= self.floor - self.roundoff)] = self.floor
        return out


@dataclass(frozen=True, eq=False, slots=True)
class Block:
    """Samples ``start`` .. ``start + len(angles)`` of a stream."""

    start: int
    angles: np.ndarray  # rad
    grip: np.ndarray | None  # m/s², or None if the stream has none
    rate: int

    @property
    def stop(self) -> int:
        return self.start + len(self.angles)

    @property
    def times(self) -> np.ndarray:
        """(m,) s: sample i at i / rate, the same floats as ``MotorStream.times``."""
        return np.arange(self.start, self.stop) / self.rate


class MotorStream:
    """The motor-angle stream at ``controller.rate`` Hz; sample i is at t = i / rate.

    ``angles`` is a whole (n,) array, or a :class:`Samples` source (the
    assembler's plan); ``grip`` (n,) m/s² is the thumb acceleration the
    strokes were simulated with (zero during holds and preparations), for
    plots, or None if unknown (with a Samples source, the source carries it).
    ``head``: rad, the drumhead angle no sample may go below (−inf if none).
    Immutable, like the dataclasses it travels with.
    """

    __slots__ = (
        "name",
        "samples",
        "onsets",
        "markers",
        "controller",
        "tempo_map",
        "source",
        "head",
    )

    def __init__(
        self,
        name: str,
        angles: np.ndarray | Samples,
        onsets: Sequence[Onset] = (),
        markers: Sequence[Marker] = (),
        controller: Controller | None = None,
        tempo_map: TempoMap | None = None,
        source: str | None = None,
        grip: np.ndarray | None = None,
        head: float = -math.inf,
    ):
        if isinstance(angles, (ArraySamples, PieceSamples)):
            samples: Samples = angles
        else:
            samples = ArraySamples(np.asarray(angles), None if grip is None else np.asarray(grip))
        values = {
            "name": name,
            "samples": samples,
            "onsets": Onsets.of(onsets),
            "markers": tuple(markers),
            "controller": controller if controller is not None else Controller(),
            "tempo_map": tempo_map,
            "source": source,
            "head": head,
        }
        for key, value in values.items():
            object.__setattr__(self, key, value)

    def __setattr__(self, key, value):
        raise AttributeError(f"MotorStream is immutable: cannot set {key!r}")

    def __reduce__(self):
        # Pickled by its slots (drumc.compiled): __setattr__ forbids the default restore.
        return _stream_from_slots, (tuple(getattr(self, key) for key in self.__slots__),)

    def replace(self, **changes) -> MotorStream:
        """A copy with ``changes`` (constructor arguments).  New ``angles`` replace the
        samples, and with them the grip: give ``grip=`` too to keep one."""
        values: dict[str, Any] = {
            "name": self.name,
            "angles": self.samples,
            "onsets": self.onsets,
            "markers": self.markers,
            "controller": self.controller,
            "tempo_map": self.tempo_map,
            "source": self.source,
            "head": self.head,
        }
        return MotorStream(**(values | changes))

    name: str
    samples: Samples
    onsets: Onsets
    markers: tuple[Marker, ...]
    controller: Controller
    tempo_map: TempoMap | None
    source: str | None
    head: float

    @property
    def rate(self) -> int:
        return self.controller.rate

    @property
    def length(self) -> int:
        """Number of samples."""
        return self.samples.length

    def __len__(self) -> int:
        return self.samples.length

    @property
    def envelope(self) -> tuple[float, float]:
        """(lowest, highest) angle any written sample may take, rad."""
        return max(self.head, self.controller.min_angle), self.controller.max_angle

    def blocks(self, size: int = BLOCK) -> Iterator[Block]:
        """The samples in order, ``size`` at a time (the last block may be shorter)."""
        for start in range(0, self.length, size):
            yield self.window(start, start + size)

    def window(self, start: int, stop: int) -> Block:
        """Samples ``start`` .. ``stop`` (clipped to the stream) as one block."""
        start, stop = max(0, start), min(self.length, stop)
        stop = max(start, stop)
        return Block(
            start, self.samples.angles(start, stop), self.samples.grip(start, stop), self.rate
        )

    @property
    def angles(self) -> np.ndarray:
        """All angles (n,) rad as one array (a new one for a planned stream)."""
        if isinstance(self.samples, ArraySamples):
            return self.samples.values
        return self.samples.angles(0, self.length)

    @property
    def grip(self) -> np.ndarray | None:
        """All grip values (n,) m/s², or None."""
        if isinstance(self.samples, ArraySamples):
            return self.samples.grip_values
        return self.samples.grip(0, self.length)

    def written_angles(self, decimals: int = ANGLE_DECIMALS) -> np.ndarray:
        """All angles as text outputs write them (see :func:`written`)."""
        return written(self.angles, self.envelope, decimals)

    @property
    def duration(self) -> float:
        return self.length / self.rate

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.length) / self.rate


def written(
    angles: np.ndarray, envelope: tuple[float, float], decimals: int = ANGLE_DECIMALS
) -> np.ndarray:
    """``angles`` rounded to ``decimals`` places, never outside ``envelope``.

    The nearest decimal, except where it would cross a limit: there the
    nearest one on the safe side (a stick resting on the head is written
    at or above the head, however its angle rounds).  Element-wise, so a
    block gives the same values as the whole stream.
    """
    scale = 10.0**decimals
    low, high = envelope
    return round_inside(np.asarray(angles, dtype=float) * scale, low * scale, high * scale) / scale


def round_inside(values: np.ndarray, low: float, high: float) -> np.ndarray:
    """``values`` (n,) rounded to the nearest integer, but never across [low, high].

    Only values that rounding pushed across a limit move, onto the limit
    rounded inward (ceil for ``low``, floor for ``high``); a value already more
    than one step beyond a limit (a stream no verdict accepted) stays as it is.
    """
    v = np.asarray(values, dtype=float)
    q = np.rint(v)
    if math.isfinite(low):
        q = np.where((q < low) & (v >= low - 1), math.ceil(low), q)
    if math.isfinite(high):
        q = np.where((q > high) & (v <= high + 1), math.floor(high), q)
    return q


def _stream_from_slots(values: tuple) -> MotorStream:
    """A pickled MotorStream (``MotorStream.__reduce__``)."""
    stream = object.__new__(MotorStream)
    for key, value in zip(MotorStream.__slots__, values, strict=True):
        object.__setattr__(stream, key, value)
    return stream
