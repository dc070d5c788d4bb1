"""Per-sample channels for feedforward and scheduling: velocity, acceleration, impacts, notes.

The sampled angle has a kink at every impact: the head, not the motor,
reverses the stick there.  A central difference across an impact averages
the speed before and after it and reads ≈ 0 at the very sample where the
stick arrives fastest, which would make a feedforward or spline controller
slow the stick down before the head.  So the derivatives here never combine
samples from both sides of an impact.

The impacts cut the samples into *pieces*: sample j starts a new piece when
an impact lies in ((j − 1)/rate, j/rate], so the first sample at or after an
impact belongs to the side after it.  Within a piece the stick's angle is
smooth and the usual 3-point differences are used; at a piece's ends they
become one-sided (backward at its last sample, before an impact; forward at
its first, after one).  The two ends of the stream are piece ends too.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..errors import DrumcError
from ..stream import BLOCK, Marker, MotorStream, written

# Samples read on each side of a block: the 3-point differences at a piece's ends
# reach two samples along it, so two are enough to give every sample of the block
# the value it has in the whole stream.
CONTEXT = 2

NO_NOTE = -1  # note id of samples no note owns


@dataclass(frozen=True, eq=False)
class Channels:
    """Every per-sample channel of a stream, each (n,) (docs/outputs.md, "Feedforward ...")."""

    time: np.ndarray  # s, i / rate
    angle: np.ndarray  # rad
    written: np.ndarray  # rad, as text outputs write it (MotorStream.written_angles)
    velocity: np.ndarray  # rad/s, never differenced across an impact
    accel: np.ndarray  # rad/s², likewise
    impact: np.ndarray  # int8: 1 on the first sample at or after each impact
    note: np.ndarray  # int64: the owning note's index, NO_NOTE for none
    grip: np.ndarray  # m/s², the thumb's acceleration; 0 where there is none
    start: int = 0  # the stream's sample index of the first value (a block's start)


def channels(stream: MotorStream) -> Channels:
    """All channels of ``stream``; a DrumcError if an angle is not finite."""
    angles = finite_angles(stream)
    n, rate = len(angles), stream.rate
    hits = impact_samples([o.time for o in stream.onsets], n, rate)
    grip = np.zeros(n) if stream.grip is None else np.asarray(stream.grip, dtype=float)
    return Channels(
        time=stream.times,
        angle=angles,
        written=stream.written_angles(),
        velocity=velocity(angles, rate, hits),
        accel=acceleration(angles, rate, hits),
        impact=impact_flags(hits, n),
        note=note_ids(stream.markers, n, rate),
        grip=grip,
    )


def channel_blocks(stream: MotorStream, size: int = BLOCK) -> Iterator[Channels]:
    """The channels of ``stream`` ``size`` samples at a time, equal to slices of ``channels``."""
    impacts = np.sort(stream.onsets.times)
    owners = _owner_table(stream.markers, stream.rate)
    for lo in range(0, stream.length, size):
        yield window_channels(stream, lo, min(lo + size, stream.length), impacts, owners)


def window_channels(
    stream: MotorStream, lo: int, hi: int, impacts: np.ndarray | None = None, owners=None
) -> Channels:
    """Channels of samples lo..hi, from a window CONTEXT samples wider on each side.

    impacts: the onset times (k,) s, sorted; owners: ``_owner_table(markers, rate)``
    (both worked out here if not given; ``channel_blocks`` gives them once).
    """
    rate = stream.rate
    impacts = np.sort(stream.onsets.times) if impacts is None else impacts
    owners = _owner_table(stream.markers, rate) if owners is None else owners
    a, b = max(0, lo - CONTEXT), min(stream.length, hi + CONTEXT)
    block = stream.window(a, b)
    angles = block.angles
    if not np.all(np.isfinite(angles)):
        bad = a + int(np.flatnonzero(~np.isfinite(angles))[0])
        raise DrumcError(f"stream {stream.name!r} has a non-finite angle at sample {bad}")
    times = block.times
    # Impacts whose first sample at or after lies in the window (earlier ones would
    # only mark the window's first sample, which is a piece end already).
    near = impacts[
        np.searchsorted(impacts, (a - 1) / rate) : np.searchsorted(impacts, times[-1], side="right")
    ]
    hits = np.searchsorted(times, near, side="left")
    keep = slice(lo - a, hi - a)
    grip = np.zeros(len(angles)) if block.grip is None else block.grip
    starts, ids = owners
    return Channels(
        time=times[keep],
        angle=angles[keep],
        written=written(angles[keep], stream.envelope),
        velocity=velocity(angles, rate, hits)[keep],
        accel=acceleration(angles, rate, hits)[keep],
        impact=impact_flags(hits, len(angles))[keep],
        note=ids[np.searchsorted(starts, np.arange(lo, hi), side="right") - 1],
        grip=grip[keep],
        start=lo,
    )


def _owner_table(markers: tuple[Marker, ...], rate: int) -> tuple[np.ndarray, np.ndarray]:
    """(starts, owners): sample i belongs to owners[j], j the last index with starts[j] ≤ i
    (as in ``note_ids``: a sentinel NO_NOTE from sample 0, the later marker on a tie)."""
    starts = np.maximum(marker_samples(markers, rate), 0)
    owners = np.array([NO_NOTE if m.note is None else m.note for m in markers], dtype=np.int64)
    order = np.argsort(starts, kind="stable")
    return np.concatenate([[0], starts[order]]), np.concatenate([[NO_NOTE], owners[order]])


def finite_angles(stream: MotorStream) -> np.ndarray:
    """The angles (n,) as float64, or a DrumcError naming the first non-finite sample."""
    angles = np.asarray(stream.angles, dtype=float)
    if not np.all(np.isfinite(angles)):
        bad = int(np.flatnonzero(~np.isfinite(angles))[0])
        raise DrumcError(f"stream {stream.name!r} has a non-finite angle at sample {bad}")
    return angles


def impact_samples(times, n: int, rate: int) -> np.ndarray:
    """The first sample at or after each impact time: (k,) int64, ``n`` when past the end.

    "At or after" compares with the sample times i / rate (the CSV's ``time_s``),
    so an impact landing exactly on a sample flags that sample.
    """
    t = np.asarray(times, dtype=float)
    # searchsorted(arange(n) / rate, t) without the (n,) array: ceil(t · rate) is off by at
    # most one sample from rounding, and the comparisons below use i / rate itself.
    hits = np.clip(np.ceil(t * rate), 0, n).astype(np.int64)
    while True:
        down = (hits > 0) & ((hits - 1) / rate >= t)
        up = (hits < n) & (hits / rate < t)
        if not (down.any() or up.any()):
            return hits
        hits = hits - down + up


def impact_flags(hits: np.ndarray, n: int) -> np.ndarray:
    """(n,) int8: 1 on every sample in ``hits`` (several impacts on one sample still give 1)."""
    flags = np.zeros(n, dtype=np.int8)
    flags[hits[hits < n]] = 1
    return flags


def pieces(hits: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """First and last sample of every piece between impacts: two (p,) int64 arrays."""
    hits = np.asarray(hits, dtype=np.int64)
    first = np.unique(np.concatenate([[0], hits[hits < n]])) if n else np.zeros(0, np.int64)
    last = np.append(first[1:], n) - 1
    return first, last


def velocity(angles: np.ndarray, rate: int, hits=()) -> np.ndarray:
    """Angular velocity (n,) rad/s, never differenced across an impact.

    angles: (n,) rad; hits: (k,) first samples after the impacts (``impact_samples``).
    Central differences inside a piece, the 3-point one-sided (second-order)
    differences at its ends, a 2-point difference in a piece of two samples
    and 0 for a sample alone between two impacts (the stick chattering on
    the head, at the top of a bounce shorter than two samples).
    """
    a = np.asarray(angles, dtype=float)
    v = np.zeros(len(a))
    v[1:-1] = a[2:] - a[:-2]
    v *= rate / 2
    # Only the pieces' end samples differ from the central difference: overwrite those.
    first, last = pieces(hits, len(a))
    s, e = first[last - first >= 2], last[last - first >= 2]
    v[s] = (-3 * a[s] + 4 * a[s + 1] - a[s + 2]) * (rate / 2)
    v[e] = (3 * a[e] - 4 * a[e - 1] + a[e - 2]) * (rate / 2)
    s, e = first[last - first == 1], last[last - first == 1]
    v[s] = v[e] = (a[e] - a[s]) * rate
    v[first[first == last]] = 0.0
    return v


def acceleration(angles: np.ndarray, rate: int, hits=()) -> np.ndarray:
    """Angular acceleration (n,) rad/s², never differenced across an impact.

    Central second differences inside a piece, the one-sided second difference
    of the piece's first or last three samples at its ends, and 0 in a piece of
    fewer than three samples (no second difference fits between its impacts).
    """
    a = np.asarray(angles, dtype=float)
    acc = np.zeros(len(a))
    acc[1:-1] = a[2:] - 2 * a[1:-1] + a[:-2]
    first, last = pieces(hits, len(a))
    s, e = first[last - first >= 2], last[last - first >= 2]
    acc[s] = a[s + 2] - 2 * a[s + 1] + a[s]
    acc[e] = a[e] - 2 * a[e - 1] + a[e - 2]
    short = last - first < 2
    acc[first[short]] = acc[last[short]] = 0.0
    acc *= float(rate) ** 2
    return acc


def note_ids(markers: tuple[Marker, ...], n: int, rate: int) -> np.ndarray:
    """(n,) int64: the index of the note each sample belongs to, NO_NOTE for none.

    Every marker (note, preparation, rest) starts on a sample and owns the
    samples up to the next marker.  A note owns its stroke and the hold after
    it (the stick staying where the note left it); a preparation belongs to
    the note it prepares; rests, preparations into rests and the hold before
    the first marker belong to no note.
    """
    starts = marker_samples(markers, rate)
    owners = np.array([NO_NOTE if m.note is None else m.note for m in markers], dtype=np.int64)
    order = np.argsort(starts, kind="stable")
    # A sentinel owner from sample 0; on a tie the later marker wins (the earlier is empty).
    starts = np.concatenate([[0], np.clip(starts[order], 0, n)])
    owners = np.concatenate([[NO_NOTE], owners[order]])
    return np.repeat(owners, np.diff(np.append(starts, n)))


def marker_samples(markers: tuple[Marker, ...], rate: int) -> np.ndarray:
    """The sample each marker starts on, in marker order: (m,) int64.

    Markers are laid on samples (their times are i / rate), so rounding is exact.
    """
    return np.rint(np.array([m.time for m in markers], dtype=float) * rate).astype(np.int64)
