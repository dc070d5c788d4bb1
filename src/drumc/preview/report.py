"""What the tracked stick did against what the stream asked: per note and in sum.

A commanded impact (an onset of the stream) is struck when the tracked stick
hits the head near it: the nearest tracked impact within ``EARLY`` s before
and ``LATE`` s after it, but never past halfway to a neighbouring commanded
impact, so each tracked impact answers at most one.  A note hits when its
first commanded impact is struck; its lag is the tracked impact's time minus
the stream's, its speed ratio the tracked impact speed over the stream's
(how loud the audience hears it, against how loud it was written).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..program import Program
from ..stream import MotorStream
from .loop import UNSTABLE_ERROR, Trace
from .schedule import owners

EARLY = 0.03  # s a tracked impact may come before the commanded one
LATE = 0.06  # s it may come after


@dataclass(frozen=True, slots=True)
class NoteFigures:
    """One note. ``hit`` is None for a note that never strikes the head."""

    note: int
    stroke: str
    line: int | None
    column: int | None
    hit: bool | None
    lag_ms: float | None
    speed_ratio: float | None
    saturated_ms: float
    onsets_commanded: int
    onsets_struck: int
    commanded_s: float | None
    tracked_s: float | None
    max_error_rad: float

    def as_dict(self) -> dict:
        return {name: getattr(self, name) for name in self.__slots__}


def note_figures(
    stream: MotorStream, program: Program | None, trace: Trace, reference: np.ndarray
) -> tuple[list[NoteFigures], dict]:
    """Per-note figures and the onset matching ({onset index: tracked impact index})."""
    repeat = max(1, round(trace.rate / stream.rate))
    owner = np.repeat(owners(stream), repeat)[: len(trace.angle)]
    error = np.abs(reference[: len(trace.angle)] - trace.angle)
    onsets = sorted(range(len(stream.onsets)), key=lambda j: stream.onsets[j].time)
    times = np.array([stream.onsets[j].time for j in onsets])
    match = _match(times, trace.impact_times)
    struck = {onsets[j]: i for j, i in match.items()}
    spans = {n.index: n.span for n in program.notes} if program else {}
    first: dict[int, int] = {}
    count: dict[int, list[int]] = {}
    for j in onsets:
        note = stream.onsets[j].note
        first.setdefault(note, j)
        count.setdefault(note, []).append(j)
    strokes: dict[int, str] = {
        m.note: m.label for m in stream.markers if m.kind == "note" and m.note is not None
    }
    if program:
        strokes |= {n.index: n.stroke for n in program.notes}
    sat_ms = np.bincount(owner[owner >= 0], weights=trace.saturated[owner >= 0],
                         minlength=max(strokes, default=-1) + 1) * 1000.0 / trace.rate  # fmt: skip
    notes = []
    for note in sorted(strokes):
        mine = owner == note
        span = spans.get(note)
        j1 = first.get(note)  # the note's first onset
        figures: dict[str, Any] = dict(  # NoteFigures fields by name
            hit=None, lag_ms=None, speed_ratio=None, commanded_s=None, tracked_s=None
        )
        if j1 is not None:
            onset = stream.onsets[j1]
            figures.update(hit=j1 in struck, commanded_s=onset.time)
            if j1 in struck:
                i = struck[j1]
                figures.update(
                    lag_ms=float(trace.impact_times[i] - onset.time) * 1000.0,
                    speed_ratio=float(trace.impact_speeds[i] / onset.speed),
                    tracked_s=float(trace.impact_times[i]),
                )
        notes.append(
            NoteFigures(
                note=note,
                stroke=strokes[note],
                line=span.line if span else None,
                column=span.column if span else None,
                saturated_ms=float(sat_ms[note]) if note < len(sat_ms) else 0.0,
                onsets_commanded=len(count.get(note, [])),
                onsets_struck=sum(k in struck for k in count.get(note, [])),
                max_error_rad=float(error[mine].max()) if mine.any() else 0.0,
                **figures,
            )
        )
    return notes, struck


def _match(commanded: np.ndarray, tracked: np.ndarray) -> dict[int, int]:
    """{commanded index: tracked index}: the nearest tracked impact inside each window."""
    out = {}
    k = len(commanded)
    for j, t in enumerate(commanded):
        before = min(EARLY, (t - commanded[j - 1]) / 2) if j > 0 else EARLY
        after = min(LATE, (commanded[j + 1] - t) / 2) if j + 1 < k else LATE
        a = np.searchsorted(tracked, t - before, side="left")
        b = np.searchsorted(tracked, t + after, side="right")
        if a < b:
            i = a + int(np.argmin(np.abs(tracked[a:b] - t)))
            out[j] = int(i)
    return out


def summary(
    stream: MotorStream, notes: list[NoteFigures], struck: dict, trace: Trace, reference, info
) -> dict:
    """The whole run in figures (``info``: plant name, feedforward, … added as they are)."""
    n = len(trace.angle)
    error = reference[:n] - trace.angle
    worst = int(np.argmax(np.abs(error))) if n else 0
    expected = [x for x in notes if x.hit is not None]
    lags = [x for x in expected if x.lag_ms is not None]
    worst_lag = max(lags, key=_abs_lag, default=None)
    line_at = _line_at(stream, notes, worst // max(1, round(trace.rate / stream.rate)))
    return {
        **info,
        "duration_s": len(reference) / trace.rate,
        "simulated_s": n / trace.rate,
        # Unstable: the run diverged, or the linearised loop is (a torque limit can
        # hold an unstable loop to a bounded oscillation that never diverges).
        "unstable": trace.unstable or not info.get("linear_stable", True),
        "diverged": trace.unstable,
        "unstable_at_s": n / trace.rate if trace.unstable else None,
        "tracking_rms_rad": float(np.sqrt(np.mean(error**2))) if n else 0.0,
        "max_error_rad": float(abs(error[worst])) if n else 0.0,
        "max_error_at_s": worst / trace.rate,
        "max_error_line": line_at,
        "notes": len(notes),
        "notes_striking": len(expected),
        "misses": sum(not x.hit for x in expected),
        "worst_lag_ms": worst_lag.lag_ms if worst_lag else None,
        "worst_lag_line": worst_lag.line if worst_lag else None,
        "first_hit_lag_rms_ms": _rms([x.lag_ms for x in lags if x.lag_ms is not None]),
        "speed_ratio_min": min(
            (x.speed_ratio for x in lags if x.speed_ratio is not None), default=None
        ),
        "speed_ratio_median": float(np.median([x.speed_ratio for x in lags])) if lags else None,
        "onsets_commanded": len(stream.onsets),
        "onsets_struck": len(struck),
        "extra_impacts": len(trace.impact_times) - len(struck),
        "saturated_ms": float(trace.saturated.sum()) * 1000.0 / trace.rate,
        "saturated_ticks": int(trace.saturated.sum()),
        "peak_torque_nm": float(np.max(np.abs(trace.torque))) if n else 0.0,
    }


def _abs_lag(x: NoteFigures) -> float:
    """|lag| of a struck note, ms (0 for a note without one)."""
    return abs(x.lag_ms) if x.lag_ms is not None else 0.0


def _rms(values: list[float]) -> float | None:
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else None


def _line_at(stream: MotorStream, notes: list[NoteFigures], tick: int) -> int | None:
    owner = owners(stream)
    if not 0 <= tick < len(owner) or owner[tick] < 0:
        return None
    lines = {x.note: x.line for x in notes}
    return lines.get(int(owner[tick]))


WORST_SHOWN = 5  # notes listed by lag in the plain-text report


def format_report(name: str, notes: list[NoteFigures], s: dict, source: str | None = None) -> str:
    """The plain-text report: a summary, every miss, and the notes that lag most."""
    gains = "per-stroke gains" if s.get("strokes_with_own_gains") else "gains"
    lines = [
        f"preview {name}: plant {s['plant']} at {s['rate_hz']:g} Hz, {gains} kp {s['kp']:g} "
        f"ki {s['ki']:g} kd {s['kd']:g}, {'with' if s['feedforward'] else 'no'} feedforward"
        + (", lead-compensated" if s["lead"] else ""),
    ]
    if s["diverged"]:
        lines.append(
            f"  UNSTABLE: the loop diverged at {s['unstable_at_s']:.3f} s (tracking error beyond "
            f"{UNSTABLE_ERROR:g} rad) and the simulation stopped there; the linearised loop's "
            f"largest pole is |z| = {s['linear_pole_max']:.4f}"
        )
    elif s["unstable"]:
        lines.append(
            f"  UNSTABLE: the linearised loop has a pole at |z| = {s['linear_pole_max']:.4f} "
            "(> 1): these gains make the arm oscillate; only the torque limit bounds it here"
        )
    lines += [
        f"  tracking error: RMS {s['tracking_rms_rad']:.4f} rad, max {s['max_error_rad']:.4f} rad "
        f"at {s['max_error_at_s']:.3f} s{_at_line(s['max_error_line'])}",
        f"  first impacts: {s['notes_striking'] - s['misses']} of {s['notes_striking']} notes "
        f"struck, {s['misses']} missed; lag RMS {_ms(s['first_hit_lag_rms_ms'])}, worst "
        f"{_ms(s['worst_lag_ms'], signed=True)}{_at_line(s['worst_lag_line'])}; speed ratio "
        f"median {_num(s['speed_ratio_median'])}, lowest {_num(s['speed_ratio_min'])}",
        f"  all impacts: {s['onsets_struck']} of {s['onsets_commanded']} commanded impacts "
        f"struck, {s['extra_impacts']} struck that the stream does not ask for",
        f"  torque: saturated {s['saturated_ms']:.0f} ms of {s['simulated_s']:.3f} s "
        f"({s['saturated_ticks']} ticks); peak {s['peak_torque_nm']:.3f} of "
        f"{s['torque_limit_nm']:.3f} N·m at the stick",
    ]
    where = source or name
    misses = [n for n in notes if n.hit is False]
    if misses:
        lines.append("missed (the tracked stick does not strike the note's first impact):")
        lines += [f"  {_where(where, n)}  note {n.note} {n.stroke}: commanded at "
                  f"{n.commanded_s:.3f} s" for n in misses]  # fmt: skip
    lagging = sorted((n for n in notes if n.lag_ms is not None), key=lambda n: -_abs_lag(n))
    if lagging:
        lines.append(f"largest lags (of {len(lagging)} struck notes):")
        lines += [f"  {_where(where, n)}  note {n.note} {n.stroke}: lag "
                  f"{_ms(n.lag_ms, signed=True)}, speed ratio {n.speed_ratio:.2f}, saturated "
                  f"{n.saturated_ms:.0f} ms" for n in lagging[:WORST_SHOWN]]  # fmt: skip
    return "\n".join(lines)


def _where(source: str, note: NoteFigures) -> str:
    return f"{source}:{note.line}:{note.column}" if note.line else source


def _at_line(line: int | None) -> str:
    return f" (line {line})" if line else ""


def _ms(value: float | None, signed: bool = False) -> str:
    if value is None:
        return "-"
    return f"{value:+.2f} ms" if signed else f"{value:.2f} ms"


def _num(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"
