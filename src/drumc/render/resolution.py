"""Encoder resolution: bounces too small for the arm's encoder to represent.

After an impact the stick rises off the head and falls back.  If that rise
is less than one encoder count the arm's position loop cannot follow it (the
commanded motion is lost in the quantisation), so ``drumc build`` and
``drumc check`` warn about such impacts; the stream is still written.
"""

from __future__ import annotations

import numpy as np

from ..stream import BLOCK, MotorStream
from .channels import impact_samples, marker_samples


def bounce_heights(stream: MotorStream, floor: float) -> np.ndarray:
    """How high the stick rises above the head after each impact, in stream order: (k,) rad.

    The rise after impact i is the highest sample from the first sample at or
    after it up to (not including) the first sample after the next impact, or
    the next marker (the note's end), or the end of the stream; ``floor`` is
    the drumhead angle (``Assembly.floor``).  An impact followed by another
    before the next sample has no sample of its own in the air: height 0.
    """
    n = stream.length
    times = stream.onsets.times
    if n == 0 or len(times) == 0:
        return np.zeros(len(times))
    order = np.argsort(times, kind="stable")
    hits = impact_samples(times[order], n, stream.rate)
    # Stretches between consecutive impacts and markers; each impact starts one.
    bounds = np.unique(np.concatenate([[0], hits, marker_samples(stream.markers, stream.rate)]))
    bounds = bounds[(bounds >= 0) & (bounds < n)]
    tops = _stretch_tops(stream, bounds)
    own = (hits < n) & np.append(hits[1:] != hits[:-1], True)  # not shared with the next impact
    heights = np.zeros(len(times))
    where = np.searchsorted(bounds, hits[own])
    heights[order[own]] = np.maximum(tops[where] - floor, 0.0)
    return heights


def _stretch_tops(stream: MotorStream, bounds: np.ndarray) -> np.ndarray:
    """The highest sample of each stretch bounds[i]..bounds[i + 1] (the last to the end),
    read block by block: a stretch across a block edge takes the larger of its parts."""
    tops = np.full(len(bounds), -np.inf)
    n = stream.length
    for start in range(0, n, BLOCK):  # the angles alone: the grip is not needed here
        stop = min(n, start + BLOCK)
        angles = stream.samples.angles(start, stop)
        inner = bounds[(bounds > start) & (bounds < stop)]
        cuts = np.concatenate([[start], inner]) - start
        parts = np.maximum.reduceat(angles, cuts)
        np.maximum.at(tops, np.searchsorted(bounds, cuts + start, side="right") - 1, parts)
    return tops


def unresolved(stream: MotorStream, floor: float) -> int:
    """Number of impacts whose bounce is below one encoder count."""
    counts = bounce_heights(stream, floor) * stream.controller.counts_per_rad
    return int(np.count_nonzero(counts < 1.0))


def resolution_warning(stream: MotorStream, floor: float) -> str | None:
    """The one-line warning for ``drumc build``/``check``, or None when every bounce resolves."""
    count = unresolved(stream, floor)
    if not count:
        return None
    cpr = stream.controller.counts_per_rad
    impacts = "1 impact bounces" if count == 1 else f"{count} impacts bounce"
    return (
        f"drumc: warning: {impacts} less than one encoder count "
        f"({1 / cpr:.2g} rad at {cpr:.4g} counts/rad); the arm cannot resolve them"
    )
