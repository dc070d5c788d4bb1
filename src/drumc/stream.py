"""The compiler's product: the motor-angle stream and what happens in it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from .controller import Controller
from .errors import Span
from .timing import TempoMap

MarkerKind = Literal["note", "rest", "prep"]

ANGLE_DECIMALS = 9  # rad, in every text output: far below an encoder count and the solver's error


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


@dataclass(frozen=True, eq=False)
class MotorStream:
    """angles: (n,) rad at ``controller.rate`` Hz; sample i is at t = i / rate.

    grip: (n,) m/s², the thumb acceleration the strokes were simulated with
    (zero during holds and preparations), for plots; None if unknown.
    head: rad, the drumhead angle no sample may go below (−inf if none).
    """

    name: str
    angles: np.ndarray
    onsets: tuple[Onset, ...]
    markers: tuple[Marker, ...]
    controller: Controller
    tempo_map: TempoMap | None = None
    source: str | None = None
    grip: np.ndarray | None = None
    head: float = -math.inf

    @property
    def rate(self) -> int:
        return self.controller.rate

    @property
    def envelope(self) -> tuple[float, float]:
        """(lowest, highest) angle any written sample may take, rad."""
        return max(self.head, self.controller.min_angle), self.controller.max_angle

    def written_angles(self, decimals: int = ANGLE_DECIMALS) -> np.ndarray:
        """The angles rounded to ``decimals`` places, never outside ``envelope``.

        The nearest decimal, except where it would cross a limit: there the
        nearest one on the safe side (a stick resting on the head is written
        at or above the head, however its angle rounds).
        """
        scale = 10.0**decimals
        low, high = self.envelope
        return round_inside(self.angles * scale, low * scale, high * scale) / scale

    @property
    def duration(self) -> float:
        return len(self.angles) / self.rate

    @property
    def times(self) -> np.ndarray:
        return np.arange(len(self.angles)) / self.rate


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
