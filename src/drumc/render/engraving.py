"""Notation layout: a placed program as bars of quantized chords, for the notation output.

Pure Python on exact fractions, no music21 (``drumc.render.notation`` writes
the MusicXML from this layout).  A note's written value comes from its
written position, never from the stream: positions in quarter-note beats
(``PlacedNote.beats``) snap to the nearest point of the 32nd-note grid
(1/8 quarter) or the sixteenth-triplet grid (1/6 quarter), whichever is
closer (the 32nd on a tie).  Notes of one voice at one grid point are one
chord; a drum struck twice there keeps its last hit as the note and its
earlier hits (a two-hand flam) become grace notes, like the hits before a
stroke's ``main_hit`` (``flam``, ``drag``).

Each chord lasts to the next chord of its voice, as the longest plain,
dotted or triplet value that fits, never across a bar line, and from an
off-beat position never across the next beat; the rest of the gap is rests,
cut at every beat.  Hands and feet are two voices: the drums whose voice is
``kick`` are the feet (stems down), every other drum the hands (stems up).
Free time (a note before beat 0, or a score with no tempo, meter or origin)
is notated on the tempo map's own beats: a free prelude in whole bars of the
first meter numbered 0, −1, … before bar 1, a free-time score at its
nominal 60 bpm (one beat a second), each marked with a "free time" text.
"""

from __future__ import annotations

import bisect
import math
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, replace
from fractions import Fraction
from typing import Literal

from ..dynamics import DEFAULT_SPEEDS, LEVELS
from ..kit import Kit
from ..program import PlacedNote, Program
from ..timing import TempoMap
from .plot import is_metric

GRID = (8, 6)  # grid points per quarter note: 32nd notes and sixteenth-note triplets
# Written values in quarters, longest first: plain and dotted whole … 32nd, and the
# triplet quarter … triplet 64th (every gap between grid points is a multiple of 1/24).
VALUES = tuple(
    sorted(
        {Fraction(v) for v in ("4", "3", "2", "3/2", "1", "3/4", "1/2", "3/8", "1/4", "1/8")}
        | {Fraction(v) for v in ("2/3", "1/3", "1/6", "1/12", "1/24")},
        reverse=True,
    )
)
FEET_VOICES = ("kick",)  # drum voices written in the lower voice, stems down
FREE_TIME = "free time"

MarkKind = Literal["dynamic", "crescendo", "diminuendo", "tempo", "words"]


@dataclass(frozen=True, slots=True)
class Hit:
    """One notated note of a chord: its drum, its arm, the score note it writes,
    whether it is accented and the arms of the grace notes before it."""

    drum: str
    arm: str | None
    note: int
    accent: bool = False
    graces: tuple[str | None, ...] = ()


@dataclass(frozen=True, slots=True)
class Event:
    """A chord (``hits``) or a rest (no hits) at ``offset`` quarters into its bar."""

    offset: Fraction
    length: Fraction
    hits: tuple[Hit, ...] = ()

    @property
    def sticking(self) -> str:
        """The arms that play it: the graces' in lower case, then the notes', joined by +."""
        graces = "".join(a.lower() for h in self.hits for a in h.graces if a)
        return graces + "+".join(dict.fromkeys(h.arm for h in self.hits if h.arm))


@dataclass(frozen=True, slots=True)
class Bar:
    number: int
    start: Fraction  # quarter-note beats from bar 1
    length: Fraction  # quarters
    meter: tuple[int, int]
    voices: tuple[tuple[Event, ...], ...]  # hands, then feet; a voice with no notes is ()


@dataclass(frozen=True, slots=True)
class Mark:
    """A direction at ``beat``: a dynamic level, a hairpin to ``until``, a tempo
    (``bpm``; ``text`` "accel."/"rit." for a ramp's start) or words."""

    beat: Fraction
    kind: MarkKind
    text: str = ""
    bpm: float | None = None
    until: Fraction | None = None


@dataclass(frozen=True, slots=True)
class Layout:
    bars: tuple[Bar, ...]
    marks: tuple[Mark, ...]
    one_line: bool  # a single-stick score: a one-line snare staff
    sticking: bool  # several arms: the hands' sticking is written


def quantize(beat: float) -> Fraction:
    """The grid point nearest ``beat`` (quarters): 1/8 or 1/6 of a quarter, 1/8 on a tie."""
    best = min((abs(round(beat * n) / n - beat), i, round(beat * n), n) for i, n in enumerate(GRID))
    return Fraction(best[2], best[3])


def value_at_most(length: Fraction) -> Fraction:
    """The longest written value not longer than ``length`` (> 0, a multiple of 1/24)."""
    return next(v for v in VALUES if v <= length)


def layout(program: Program) -> Layout:
    """The program's notes, dynamics, tempi and meters as bars of chords."""
    tm = program.tempo_map or TempoMap()
    kit = program.kit
    placed = [(_position(n, tm), n) for n in program.notes]
    feet = {d for d in kit.drums if kit.sound(d).voice in FEET_VOICES} if kit else set()
    chords: dict[tuple[int, Fraction], list[tuple[float, PlacedNote]]] = defaultdict(list)
    for beat, note in placed:
        note = replace(note, drum=_drum(note, kit))
        chords[(1 if note.drum in feet else 0, quantize(beat))].append((beat, note))
    bars = _bars(tm, [q for _, q in chords] or [Fraction(0)])
    voices = sorted({v for v, _ in chords}) or [0]
    # Each voice's grid points in order, so a bar finds its own by bisection.
    points = {v: sorted(q for w, q in chords if w == v) for v in voices}
    laid = tuple(
        Bar(
            b.number,
            b.start,
            b.length,
            b.meter,
            tuple(_voice(b, chords, v, points[v]) for v in voices),
        )
        for b in bars
    )
    metric = is_metric(program.tempo_map)
    first = bars[0].start
    marks = [*_tempo_marks(tm, first, metric), *_dynamic_marks(program, tm, placed, first)]
    if first < 0 or not metric:
        marks.append(Mark(first, "words", FREE_TIME))
    several = kit is not None and len(kit.arms) > 1
    return Layout(laid, tuple(sorted(marks, key=lambda m: m.beat)), kit is None, several)


def _drum(note: PlacedNote, kit: Kit | None) -> str:
    """The drum a note strikes: its own, else its arm's first drum (the default)."""
    if note.drum is not None:
        return note.drum
    if kit is not None and note.arm in kit.arms:
        return kit.arms[note.arm].drums[0]
    return "snare"


def _position(note: PlacedNote, tm: TempoMap) -> float:
    """Its written position in beats: metric, or a free-time start on the tempo map."""
    return note.beats if note.beats is not None else float(tm.beats(note.start))


def _bars(tm: TempoMap, points: Iterable[Fraction]) -> list[Bar]:
    """Every bar from the one holding the earliest point to the one holding the latest
    (a free prelude: whole bars of the first meter before bar 1)."""
    first, last = min(points), max(points)
    meter, _ = tm.meter_at_bar(1)
    length = Fraction(4 * meter.numerator, meter.denominator)
    bars = []
    lead = math.ceil(-first / length) if first < 0 else 0
    for i in range(lead):  # the free prelude: whole bars of the first meter before bar 1
        bars.append(
            Bar(
                1 - lead + i, -length * (lead - i), length, (meter.numerator, meter.denominator), ()
            )
        )
    # From the bar of the first note (a passage built with --from starts there).
    number = 1 if first < 0 else tm.beats_to_bar_beat(float(first))[0]
    while True:
        m, start = tm.meter_at_bar(number)
        begin = Fraction(start)
        if begin > last:
            break
        length = Fraction(4 * m.numerator, m.denominator)
        bars.append(Bar(number, begin, length, (m.numerator, m.denominator), ()))
        number += 1
    return bars


def _voice(bar: Bar, chords, voice: int, points: list[Fraction]) -> tuple[Event, ...]:
    """The chords and rests of ``voice`` (its grid points in order: ``points``) that fill
    ``bar``; () if it has no notes there."""
    end = bar.start + bar.length
    inside = points[bisect.bisect_left(points, bar.start) : bisect.bisect_left(points, end)]
    if not inside:
        return ()
    events: list[Event] = []
    cursor = Fraction(0)
    for i, q in enumerate(inside):
        at = q - bar.start
        events += _rests(cursor, at)
        stop = (inside[i + 1] - bar.start) if i + 1 < len(inside) else bar.length
        if at.denominator != 1:  # off the beat: never across the next beat
            stop = min(stop, Fraction(math.floor(at) + 1))
        length = value_at_most(stop - at)
        events.append(Event(at, length, _hits(chords[(voice, q)])))
        cursor = at + length
    events += _rests(cursor, bar.length)
    return tuple(events)


def _rests(start: Fraction, stop: Fraction) -> list[Event]:
    """Rests filling [start, stop) quarters of a bar, cut at every beat."""
    rests = []
    while start < stop:
        edge = min(stop, Fraction(math.floor(start) + 1))
        length = value_at_most(edge - start)
        rests.append(Event(start, length))
        start += length
    return rests


def _hits(group: list[tuple[float, PlacedNote]]) -> tuple[Hit, ...]:
    """One hit per drum at a grid point: its last note, the earlier ones as its graces."""
    by_drum: dict[str, list[PlacedNote]] = defaultdict(list)
    for _, note in sorted(group, key=lambda bn: (bn[0], bn[1].index)):
        by_drum[note.drum or "snare"].append(note)  # drums filled in by layout()
    hits = []
    for drum, notes in by_drum.items():
        main = notes[-1]
        graces = [a for n in notes[:-1] for a in (n.arm,) * (1 + _stroke_graces(n))]
        graces += [main.arm] * _stroke_graces(main)
        accent = main.dynamic is not None and main.dynamic.accent > 1
        hits.append(Hit(drum, main.arm, main.index, accent, tuple(graces)))
    return tuple(hits)


def _stroke_graces(note: PlacedNote) -> int:
    """The hits a stroke plays before its main hit (a flam's one, a drag's two)."""
    return max(0, int(getattr(note.spec, "main_hit", 1)) - 1)


def _tempo_marks(tm: TempoMap, first: Fraction, metric: bool) -> list[Mark]:
    """The tempo at the first bar, then every tempo change; a ramp's start says
    accel. or rit., its end the tempo it reaches."""
    start = float(max(first, Fraction(0)))
    marks = [Mark(first, "tempo", bpm=float(tm.bpm(start)))]
    if not metric:
        return marks
    for p in tm.points:
        at = quantize(p.beat)
        if p.ramp_to is not None and p.until is not None:
            text = "accel." if p.ramp_to > p.bpm else "rit."
            marks.append(Mark(at, "tempo", text, p.bpm))
            marks.append(Mark(quantize(p.until), "tempo", bpm=p.ramp_to))
        else:
            marks.append(Mark(at, "tempo", bpm=p.bpm))
    # Changes before the first bar (a passage) are in the tempo written there.
    return _dedupe_tempo([m for m in marks if m.beat >= first])


def _dedupe_tempo(marks: list[Mark]) -> list[Mark]:
    """One tempo mark per beat (the later one, which governs), in order."""
    by_beat: dict[Fraction, Mark] = {}
    for m in marks:
        by_beat[m.beat] = m
    return [by_beat[b] for b in sorted(by_beat)]


def level_of(speed: float) -> str:
    """The level of the default table nearest ``speed`` (rad/s) in decibels."""
    return min(
        zip(LEVELS, DEFAULT_SPEEDS, strict=True), key=lambda ls: abs(math.log(ls[1] / speed))
    )[0]


def _note_level(note: PlacedNote) -> str | None:
    """A note's own level: its dyn=, or its vel= as the nearest level."""
    d = note.dynamic
    if d is None or d.speed is None:
        return None
    return d.label[4:] if d.label.startswith("dyn=") else level_of(d.speed)


def _dynamic_marks(program: Program, tm: TempoMap, placed, first: Fraction) -> list[Mark]:
    """Levels where they change and hairpins: the score's marks, and each note's own
    dyn=/vel= (the level in force is written again at the next note without one).
    A mark before the first bar (a passage) is written at the first bar."""
    # (beat, order, level or None, hairpin): score levels first, then hairpins, then notes.
    events: list[tuple[Fraction, int, str | None, Mark | None]] = []
    for m in program.dynamics:
        at = max(first, quantize(float(tm.beats(m.at)) if m.unit == "s" else m.at))
        events.append((at, 0, m.label, None))
        if m.to is not None and m.until is not None:
            until = quantize(float(tm.beats(m.until)) if m.unit == "s" else m.until)
            if until <= first:  # over before the passage: its end level is in force
                events.append((first, 0, m.to_label, None))
                continue
            kind: MarkKind = "crescendo" if m.to > m.speed else "diminuendo"
            events.append((at, 1, None, Mark(at, kind, until=until)))
            events.append((until, 0, m.to_label, None))
    for beat, note in placed:
        events.append((quantize(beat), 2, _note_level(note), None))
    marks: list[Mark] = []
    written: str | None = None
    prevailing: str | None = None
    hairpin_until: Fraction | None = None
    for at, order, level, hairpin in sorted(events, key=lambda e: (e[0], e[1])):
        if hairpin is not None:
            marks.append(hairpin)
            hairpin_until = hairpin.until
            continue
        if order == 0:
            prevailing = level
        elif level is None and not (hairpin_until is not None and at < hairpin_until):
            level = prevailing  # a note without its own level: the one in force
        if level and level != written:
            marks.append(Mark(at, "dynamic", level))
            written = level
    return _one_per_beat(marks)


def _one_per_beat(marks: list[Mark]) -> list[Mark]:
    """At most one dynamic level per beat: the last one written there."""
    levels: dict[Fraction, Mark] = {}
    others = []
    for m in marks:
        if m.kind == "dynamic":
            levels[m.beat] = m
        else:
            others.append(m)
    return [*others, *levels.values()]
