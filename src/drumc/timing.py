"""Metric time: tempo (with linear ramps), meters, bar:beat → beats → seconds.

Beats are quarter notes, counted from 0 at bar 1, beat 1.  The tempo is in
quarter notes per minute and piecewise linear *in beats*, like Csound's ``t``
statement: on a ramp from ``v`` bpm at beat ``b0`` to ``w`` bpm at beat
``b0 + L`` the tempo is ``bpm(b) = v + r·(b − b0)`` with ``r = (w − v)/L``, and
the clock time is the exact integral

    t(b) = t(b0) + ∫ 60 / bpm(β) dβ = t(b0) + (60 / r) · ln(bpm(b) / v)

(``60·(b − b0)/v`` on constant pieces), whose inverse is
``b = b0 + (v / r) · (exp(r·(t − t(b0))/60) − 1)``.  Beat 0 is at ``origin``
seconds; before beat 0 and after the last tempo point the tempo is held.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError
from .limits import MAX_BPM, MAX_NUMERATOR, MIN_BPM

DEFAULT_BPM = 60.0  # Csound's tempo when a score sets none
DENOMINATORS = (1, 2, 4, 8, 16, 32, 64)


@dataclass(frozen=True, slots=True)
class TempoPoint:
    """At ``beat`` the tempo becomes ``bpm``; with ``ramp_to`` it moves linearly to
    ``ramp_to`` bpm by beat ``until`` and holds there."""

    beat: float
    bpm: float
    ramp_to: float | None = None
    until: float | None = None


@dataclass(frozen=True, slots=True)
class MeterChange:
    bar: int
    numerator: int
    denominator: int

    @property
    def bar_beats(self) -> float:
        """Length of one bar in quarter-note beats."""
        return self.numerator * 4.0 / self.denominator


def _check_bpm(bpm: float) -> float:
    if not (math.isfinite(bpm) and MIN_BPM <= bpm <= MAX_BPM):
        raise ParameterError(f"tempo must be in [{MIN_BPM:g}, {MAX_BPM:g}] bpm, got {bpm:g}")
    return float(bpm)


def check_meter(numerator: int, denominator: int) -> None:
    if not 1 <= numerator <= MAX_NUMERATOR:
        raise ParameterError(f"meter numerator must be in [1, {MAX_NUMERATOR}], got {numerator}")
    if denominator not in DENOMINATORS:
        raise ParameterError(f"meter denominator must be one of {DENOMINATORS}, got {denominator}")


class TempoMap:
    """Beats ↔ seconds and bars ↔ beats for one score.

    Parameters
    ----------
    tempos : tempo points (any order; at most one per beat; ramps may not overlap
        the next point).  None or empty: 60 bpm throughout.
    meters : meter changes at bar starts; bar 1 defaults to 4/4.
    origin : clock time of beat 0 in seconds.
    """

    def __init__(self, tempos=(), meters=(), origin: float = 0.0):
        self.origin = float(origin)
        self.points = tuple(sorted(tempos, key=lambda p: p.beat))
        self._build_pieces()
        self.meters = self._build_meters(meters)

    # ------------------------------------------------------------ tempo
    def _build_pieces(self) -> None:
        starts, v0, v1 = [0.0], [DEFAULT_BPM], [DEFAULT_BPM]
        for i, p in enumerate(self.points):
            if p.beat < 0:
                raise ParameterError(f"a tempo change must be at beat >= 0, got {p.beat:g}")
            if i and p.beat <= self.points[i - 1].beat:
                raise ParameterError(f"two tempo changes at beat {p.beat:g}")
            bpm = _check_bpm(p.bpm)
            self._cut(starts, v0, v1, p.beat)
            v0[-1] = v1[-1] = bpm
            if p.ramp_to is not None:
                end = _check_bpm(p.ramp_to)
                if p.until is None or p.until <= p.beat:
                    raise ParameterError("a tempo ramp must end after it starts")
                nxt = self.points[i + 1].beat if i + 1 < len(self.points) else math.inf
                if p.until > nxt:
                    raise ParameterError(
                        f"tempo ramp to beat {p.until:g} overlaps the tempo change at beat {nxt:g}"
                    )
                v1[-1] = end
                starts.append(p.until)
                v0.append(end)
                v1.append(end)
        self._starts = np.array(starts)
        self._v0, self._v1 = np.array(v0), np.array(v1)
        lengths = np.append(np.diff(self._starts), np.inf)
        self._slope = np.where(np.isfinite(lengths), (self._v1 - self._v0) / lengths, 0.0)
        piece_seconds = self._elapsed(np.arange(len(starts) - 1), np.diff(self._starts))
        self._seconds = self.origin + np.concatenate([[0.0], np.cumsum(piece_seconds)])
        self._lists = tuple(
            a.tolist() for a in (self._starts, self._v0, self._slope, self._seconds)
        )

    @staticmethod
    def _cut(starts, v0, v1, beat) -> None:
        """Open a new piece at ``beat``; the open last piece is always a held tempo."""
        if beat != starts[-1]:
            starts.append(beat)
            v0.append(v1[-1])
            v1.append(v1[-1])

    def _elapsed(self, idx: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Seconds from the start of piece ``idx`` to ``d`` beats into it.  (k,) → (k,)."""
        v, r = self._v0[idx], self._slope[idx]
        ramp = r != 0
        with np.errstate(divide="ignore", invalid="ignore"):
            t_ramp = 60.0 / r * np.log1p(r * d / v)
        return np.where(ramp, t_ramp, 60.0 * d / v)

    def seconds(self, beats):
        """Clock time in s of ``beats`` (scalar or array of quarter-note beats)."""
        if isinstance(beats, (int, float)):
            return self._scalar_seconds(float(beats))
        b = np.asarray(beats, dtype=float)
        idx = np.clip(np.searchsorted(self._starts, b, side="right") - 1, 0, None)
        out = self._seconds[idx] + self._elapsed(idx, b - self._starts[idx])
        before = b < 0
        out = np.where(before, self.origin + 60.0 * b / self._v0[0], out)
        return float(out) if out.ndim == 0 else out

    def beats(self, seconds):
        """Quarter-note beats at clock time ``seconds`` (scalar or array); inverse of seconds()."""
        if isinstance(seconds, (int, float)):
            return self._scalar_beats(float(seconds))
        t = np.asarray(seconds, dtype=float)
        idx = np.clip(np.searchsorted(self._seconds, t, side="right") - 1, 0, None)
        tau = t - self._seconds[idx]
        v, r = self._v0[idx], self._slope[idx]
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            d_ramp = v / r * np.expm1(r * tau / 60.0)
        out = self._starts[idx] + np.where(r != 0, d_ramp, tau * v / 60.0)
        out = np.where(t < self.origin, (t - self.origin) * self._v0[0] / 60.0, out)
        return float(out) if out.ndim == 0 else out

    # Scalar versions of the same formulas: placement converts one event at a time,
    # where numpy's per-call overhead would dominate.
    def _scalar_seconds(self, b: float) -> float:
        if b < 0:
            return self.origin + 60.0 * b / self._lists[1][0]
        starts, v0, slope, secs = self._lists
        i = max(bisect.bisect_right(starts, b) - 1, 0)
        d, v, r = b - starts[i], v0[i], slope[i]
        return secs[i] + (60.0 / r * math.log1p(r * d / v) if r else 60.0 * d / v)

    def _scalar_beats(self, t: float) -> float:
        starts, v0, slope, secs = self._lists
        if t < self.origin:
            return (t - self.origin) * v0[0] / 60.0
        i = max(bisect.bisect_right(secs, t) - 1, 0)
        tau, v, r = t - secs[i], v0[i], slope[i]
        return starts[i] + (v / r * math.expm1(r * tau / 60.0) if r else tau * v / 60.0)

    def bpm(self, beats):
        """Instantaneous tempo at ``beats``."""
        b = np.asarray(beats, dtype=float)
        idx = np.clip(np.searchsorted(self._starts, b, side="right") - 1, 0, None)
        out = self._v0[idx] + self._slope[idx] * np.maximum(b - self._starts[idx], 0.0)
        return float(out) if out.ndim == 0 else out

    def tempo_events(self, step_beats: float = 0.125) -> list[tuple[float, float]]:
        """Piecewise-constant (beat, bpm) steps: exact on constant pieces; on ramps one
        step per ``step_beats`` whose bpm makes each step last exactly its true time."""
        if not step_beats > 0:
            raise ParameterError(f"step_beats must be > 0, got {step_beats!r}")
        events: list[tuple[float, float]] = []
        steps: Iterable[tuple[float, float]]
        for i, start in enumerate(self._starts):
            if self._slope[i] == 0:
                steps = [(float(start), float(self._v0[i]))]
            else:
                grid = np.append(
                    np.arange(start, self._starts[i + 1], step_beats), self._starts[i + 1]
                )
                dt = np.diff(self.seconds(grid))
                steps = zip(grid[:-1].tolist(), (60.0 * np.diff(grid) / dt).tolist(), strict=True)
            for beat, bpm in steps:
                if not events or abs(events[-1][1] - bpm) > 1e-9:
                    events.append((beat, bpm))
        return events

    # ------------------------------------------------------------ meters
    def _build_meters(self, meters) -> tuple[tuple[MeterChange, float], ...]:
        changes = sorted(meters, key=lambda m: m.bar)
        if not changes or changes[0].bar != 1:
            changes.insert(0, MeterChange(1, 4, 4))
        built: list[tuple[MeterChange, float]] = []
        for m in changes:
            check_meter(m.numerator, m.denominator)
            if m.bar < 1:
                raise ParameterError(f"a meter change must be at bar >= 1, got {m.bar}")
            if built and m.bar == built[-1][0].bar:
                raise ParameterError(f"two meter changes at bar {m.bar}")
            start = 0.0
            if built:
                prev, prev_start = built[-1]
                start = prev_start + (m.bar - prev.bar) * prev.bar_beats
            built.append((m, start))
        return tuple(built)

    def meter_at_bar(self, bar: int) -> tuple[MeterChange, float]:
        """The meter governing ``bar`` and the beat where that bar starts."""
        if bar < 1:
            raise ParameterError(f"bars are numbered from 1, got bar {bar}")
        current, start = self.meters[0]
        for m, s in self.meters:
            if m.bar > bar:
                break
            current, start = m, s
        return current, start + (bar - current.bar) * current.bar_beats

    def bar_beat_to_beats(self, bar: int, beat: float) -> float:
        """Quarter-note beats of ``bar:beat``; ``beat`` counts the meter's denominator
        from 1, and must lie inside the bar (the bar check)."""
        meter, start = self.meter_at_bar(bar)
        if not 1 <= beat < meter.numerator + 1:
            raise ParameterError(
                f"bar {bar} is in {meter.numerator}/{meter.denominator}: beat must be in "
                f"[1, {meter.numerator + 1}), got {beat:g}"
            )
        return start + (beat - 1) * 4.0 / meter.denominator

    def beats_to_bar_beat(self, beats: float) -> tuple[int, float]:
        """Inverse of bar_beat_to_beats for beats >= 0."""
        current, start = self.meters[0]
        for m, s in self.meters:
            if s > beats:
                break
            current, start = m, s
        bars = int(math.floor((beats - start) / current.bar_beats + 1e-9))
        bar_start = start + bars * current.bar_beats
        return current.bar + bars, 1 + (beats - bar_start) * current.denominator / 4.0

    def meter_events(self) -> list[tuple[float, int, int]]:
        """(beat, numerator, denominator) of every meter change, bar 1 first."""
        return [(s, m.numerator, m.denominator) for m, s in self.meters]
