"""Lead compensation: play each note early by the lag the loop will add to it.

Each note's samples (its preparation, the stroke and the hold after it, up
to the next marker) move earlier by the note's lag, a fraction of a tick
where needed (linear interpolation between the note's own samples, which
never leaves their range, so a shifted stroke never dips below the head).
The time the shift frees at the note's end holds its last angle; a note
shifted into the one before it takes over those samples.  Notes are
processed in score order, so where shifts disagree the later note wins.

The shifted reference is for the preview: it is not re-verified against
the safety envelope, and ``drumc build`` does not write it.
"""

from __future__ import annotations

import math

import numpy as np

from ..stream import MotorStream
from .schedule import _owner_spans

MAX_LEAD = 0.05  # s: a lag beyond this is a loop problem, not one to shift away


def lead_reference(stream: MotorStream, lead_s: dict[int, float]) -> np.ndarray:
    """(n,) rad: ``stream.angles`` with note k's samples moved ``lead_s[k]`` s earlier.

    A negative lead (the loop hits early) moves the note later.  Leads are
    clipped to ±``MAX_LEAD``.
    """
    angles = np.asarray(stream.angles, dtype=float)
    out = angles.copy()
    n = len(angles)
    for start, stop, note in _blocks(stream):
        lead = lead_s.get(note, 0.0)
        if not lead or stop - start < 2:
            continue
        shift = max(-MAX_LEAD, min(MAX_LEAD, lead)) * stream.rate  # ticks
        first = max(0, start - math.ceil(max(shift, 0.0)))
        last = min(n, stop + math.ceil(max(-shift, 0.0)))
        ticks = np.arange(first, last)
        own = np.arange(start, stop)
        out[first:last] = np.interp(ticks + shift, own, angles[start:stop])
    return out


def _blocks(stream: MotorStream):
    """(start, stop, note) of the samples each note owns, merging its preparation."""
    rate = stream.rate
    blocks: list[list[int]] = []
    for marker, stop in _owner_spans(stream):
        if marker.kind == "rest" or marker.note is None:
            continue
        start = min(max(round(marker.time * rate), 0), len(stream.angles))
        if blocks and blocks[-1][2] == marker.note and blocks[-1][1] == start:
            blocks[-1][1] = stop
        else:
            blocks.append([start, stop, marker.note])
    return [tuple(b) for b in blocks]
