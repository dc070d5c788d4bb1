"""The bar grid of a MIDI file: ticks → exact ``BAR:BEAT[±P/Q]`` score positions.

A score's meter changes only at a bar line; a MIDI time signature written
inside a bar takes effect at the next bar line (a warning says so), and the
positions are then counted on that grid, the one the score writes.  A
position is the bar, the beat in the meter's unit and, for a tick off the
beat, the exact fraction of a beat (``3:2+7/480``, or ``3:3-1/160`` just
before a beat): the score's tempo map then gives the tick's own time.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from .midifile import DrumTrack, Meter, where

NEAR_BEAT = Fraction(1, 8)  # a tick this close before a beat is written from that beat
PLAIN_DENOMINATORS = 16  # fractions with these small denominators count from the beat before


@dataclass(frozen=True, slots=True)
class Bar:
    tick: int  # where the meter starts
    number: int  # its first bar
    numerator: int
    denominator: int
    ppq: int

    @property
    def beat_ticks(self) -> Fraction:
        return Fraction(4 * self.ppq, self.denominator)

    @property
    def bar_ticks(self) -> Fraction:
        return self.numerator * self.beat_ticks


class BarGrid:
    def __init__(self, track: DrumTrack):
        self.ppq = track.ppq
        self.warnings: list[str] = []
        self.meters: list[Bar] = [Bar(0, 1, 4, 4, track.ppq)]
        self.positions: dict[int, str] = {}  # tick → position: each hit's is asked twice
        for meter in track.meters:
            self._add(track, meter)

    def _add(self, track: DrumTrack, meter: Meter) -> None:
        last = self.meters[-1]
        bars = Fraction(meter.tick - last.tick) / last.bar_ticks
        whole = -(-bars.numerator // bars.denominator)  # ceil: the next bar line
        if whole != bars:
            self.warnings.append(
                f"{track.file}: time signature {meter.numerator}/{meter.denominator} at tick "
                f"{meter.tick} falls inside bar {last.number + int(bars)}: it starts at the next "
                "bar line"
            )
        tick = last.tick + whole * last.bar_ticks
        bar = Bar(int(tick), last.number + whole, meter.numerator, meter.denominator, self.ppq)
        if tick == last.tick:
            self.meters[-1] = bar
        elif (bar.numerator, bar.denominator) != (last.numerator, last.denominator):
            self.meters.append(bar)

    def locate(self, tick: int | Fraction) -> tuple[int, Fraction, Bar]:
        """(bar, beat from 1 as a fraction, the meter in force) of ``tick``."""
        meter = next(m for m in reversed(self.meters) if m.tick <= tick)
        bars, rest = divmod(Fraction(tick) - meter.tick, meter.bar_ticks)
        return meter.number + int(bars), 1 + rest / meter.beat_ticks, meter

    def position(self, tick: int) -> str:
        """``tick`` as an exact score position."""
        if tick not in self.positions:
            self.positions[tick] = self._position(tick)
        return self.positions[tick]

    def _position(self, tick: int) -> str:
        bar, beat, meter = self.locate(tick)
        whole, part = divmod(beat, 1)
        if part == 0:
            return f"{bar}:{whole}"
        early = 1 - part <= NEAR_BEAT and whole + 1 <= meter.numerator
        if part.denominator <= PLAIN_DENOMINATORS or not early:
            return f"{bar}:{whole}+{part}"
        return f"{bar}:{whole + 1}-{1 - part}"

    def meter_lines(self) -> list[str]:
        return [f"meter {m.number}:1 {m.numerator}/{m.denominator}" for m in self.meters]


def describe(track: DrumTrack, grid: BarGrid, track_index: int, tick: int) -> str:
    """``FILE: track K, tick T (bar:beat B:X)`` for messages."""
    return f"{where(track.file, track_index, tick)} ({grid.position(tick)})"
