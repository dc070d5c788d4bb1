"""Dynamics: what a note's loudness asks of its stroke, as a first-impact speed.

A note's loudness is the speed of its first impact (rad/s).  Three things set
it, the first that applies winning:

1. the note's own ``dyn=LEVEL`` (through the orchestra's table) or ``vel=N``
   (through the MIDI preview's velocity curve, inverted);
2. the score's ``dynamics`` marks: a level from a position on, or a hairpin
   ``dynamics POS A -> B until POS`` interpolated linearly in decibels (a
   geometric progression of speed, so equal steps of time give equal steps of
   MIDI velocity);
3. nothing: the stroke plays as the orchestra wrote it.

``accent`` multiplies whichever target applies (or, without one, the stroke's
own first-impact speed as played) by the table's accent factor.
:mod:`drumc.solve` then finds the stroke start that hits at that speed.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ParameterError, Span
from .limits import MAX_ACCENT, MIN_ACCENT, MIN_VELOCITY
from .timing import TempoMap

LEVELS = ("ppp", "pp", "p", "mp", "mf", "f", "ff", "fff")

# rad/s, ppp … fff.  pp … f are the first impacts of the library's gravity family
# (Mini-ball dropped from rest at -0.20, -0.10, 0.05, 0.25 and 0.50 rad: 2.21, 3.58,
# 4.98, 6.38, 7.70 rad/s, docs/physics.md), rounded; ppp continues the steps down,
# ff and fff go up to what `single` reaches unstretched (8.99 rad/s: higher drops
# land after its restore has begun).
DEFAULT_SPEEDS = (1.2, 2.2, 3.6, 5.0, 6.4, 7.7, 8.3, 8.9)
DEFAULT_ACCENT = 1.25  # +1.9 dB, six MIDI velocity steps


@dataclass(frozen=True, slots=True)
class DynamicsTable:
    """The orchestra's table: level → target first-impact speed (rad/s), and the accent."""

    speeds: tuple[float, ...] = DEFAULT_SPEEDS
    accent: float = DEFAULT_ACCENT

    def __post_init__(self) -> None:
        if len(self.speeds) != len(LEVELS):
            raise ParameterError(f"a dynamics table has one speed per level ({len(LEVELS)})")
        for level, speed in zip(LEVELS, self.speeds, strict=True):
            if not (math.isfinite(speed) and speed > 0):
                raise ParameterError(f"dynamics {level} must be a speed > 0 rad/s, got {speed:g}")
        for (a, va), (b, vb) in zip(
            zip(LEVELS, self.speeds, strict=True),
            zip(LEVELS[1:], self.speeds[1:], strict=True),
            strict=False,
        ):
            if not va < vb:
                raise ParameterError(
                    f"dynamics levels run soft to loud: {a} ({va:g} rad/s) must be below "
                    f"{b} ({vb:g} rad/s)"
                )
        if not (math.isfinite(self.accent) and MIN_ACCENT <= self.accent <= MAX_ACCENT):
            raise ParameterError(
                f"dynamics accent is a factor in [{MIN_ACCENT:g}, {MAX_ACCENT:g}], "
                f"got {self.accent:g}"
            )

    def speed(self, level: str) -> float:
        return self.speeds[LEVELS.index(level)]


@dataclass(frozen=True)
class VelocityCurve:
    """Impact speed (rad/s) → MIDI velocity, logarithmic between two speeds.

    velocity = 1 + 126 · ln(v / soft) / ln(loud / soft), rounded and clipped
    to 1..127: ``soft`` rad/s and slower → 1, ``loud`` and faster → 127.  Equal
    speed ratios give equal velocity steps, as loudness follows the log of the
    impact energy.
    """

    soft: float = 0.3
    loud: float = 30.0

    def __post_init__(self) -> None:
        for name, value in (("soft", self.soft), ("loud", self.loud)):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"MIDI velocity {name} speed must be a number, got {value!r}")
        if not (0 < self.soft < self.loud and math.isfinite(self.loud)):
            raise ParameterError(
                f"velocity curve needs 0 < soft < loud rad/s, got soft={self.soft!r}, "
                f"loud={self.loud!r}"
            )

    def __call__(self, speeds) -> np.ndarray:
        v = np.maximum(np.asarray(speeds, dtype=float), 1e-12)
        x = 1 + 126 * np.log(v / self.soft) / math.log(self.loud / self.soft)
        return np.clip(np.rint(x), 1, 127).astype(int)


MIDI_CURVE = VelocityCurve()  # the MIDI preview's default curve


def velocity_speed(velocity: int, curve: VelocityCurve = MIDI_CURVE) -> float:
    """The impact speed (rad/s) the MIDI preview writes as ``velocity``: the inverse of
    its curve, soft · (loud/soft)^((velocity − 1)/126), so ``vel=N`` comes back as N."""
    return curve.soft * (curve.loud / curve.soft) ** ((velocity - MIN_VELOCITY) / 126)


@dataclass(frozen=True, slots=True)
class NoteDynamic:
    """What a note asks for: ``speed`` rad/s from its own dyn=/vel= (None: none given),
    ``label`` how it was written (``dyn=pp``, ``vel=90``), ``accent`` the factor its
    ``accent`` flag applies (1: none)."""

    speed: float | None = None
    label: str = ""
    accent: float = 1.0


@dataclass(frozen=True, slots=True)
class DynamicMark:
    """``dynamics POS LEVEL [-> LEVEL until POS]``: positions in ``unit`` (s or b).

    A plain mark holds its level from ``at`` on; a hairpin moves from ``speed``
    to ``to`` between ``at`` and ``until`` and then holds ``to``."""

    at: float
    unit: str
    speed: float
    label: str
    to: float | None = None
    to_label: str = ""
    until: float | None = None
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True, slots=True)
class Target:
    """A note's resolved target: first-impact ``speed`` as played (rad/s) and whence."""

    speed: float
    reason: str


class DynamicsMap:
    """The score's marks on the clock (seconds), for looking up a note's level."""

    def __init__(self, marks: tuple[DynamicMark, ...], tempo_map: TempoMap | None):
        self.tm = tempo_map or TempoMap()
        self.marks = sorted(marks, key=self._seconds_at)
        self.starts = [self._seconds_at(m) for m in self.marks]

    def _seconds(self, value: float, unit: str) -> float:
        return float(self.tm.seconds(value)) if unit == "b" else value

    def _seconds_at(self, mark: DynamicMark) -> float:
        return self._seconds(mark.at, mark.unit)

    def at(self, seconds: float, beats: float | None = None) -> Target | None:
        """The level in force at ``seconds`` (a hairpin interpolated in dB), or None;
        ``beats``, if known, is the same instant on the beat axis (saves converting it)."""
        i = bisect.bisect_right(self.starts, seconds + 1e-9) - 1
        if i < 0:
            return None
        mark = self.marks[i]
        if mark.to is None or mark.until is None:
            return Target(mark.speed, f"dynamics {mark.label}")
        u = self._fraction(mark, seconds, beats)
        speed = mark.speed * (mark.to / mark.speed) ** u
        return Target(speed, f"the hairpin {mark.label} -> {mark.to_label} ({u:.0%} of the way)")

    def overlaps(self) -> list[tuple[DynamicMark, str]]:
        """Marks that start inside an earlier hairpin, each with the message to report."""
        problems = []
        for prev, mark, start in zip(self.marks, self.marks[1:], self.starts[1:], strict=False):
            if prev.until is None:
                continue
            end = self._seconds(prev.until, prev.unit)
            if start < end - 1e-9:
                where = f"line {prev.span.line}" if prev.span else "an earlier line"
                problems.append(
                    (
                        mark,
                        f"this dynamics mark starts inside the hairpin of {where}, which "
                        f"runs until {end:.4g} s",
                    )
                )
        return problems

    def _fraction(self, mark: DynamicMark, seconds: float, beats: float | None) -> float:
        assert mark.until is not None
        if mark.unit == "b":
            here = float(self.tm.beats(seconds)) if beats is None else beats
            a, b = mark.at, mark.until
        else:
            here, a, b = seconds, mark.at, mark.until
        return min(1.0, max(0.0, (here - a) / (b - a)))
