"""Assemble: realized phrases, rests and preparations → one MotorStream.

Time grid
    A note placed at ``start`` seconds begins at sample ``round(start · rate)``
    (numpy's round-half-to-even) and lasts as many samples as its realized
    phrase.  Its onsets are at ``start_sample / rate + t_impact``: the impact
    times keep their sub-sample precision relative to the samples the arm
    actually plays.  When rounding alone makes a note begin one sample before
    the previous one ends, the earlier phrase loses that sample; a real overlap
    (more than half a sample) is an error at the later note.

Anchors
    A note anchored at its impact (``anchor impact``) has ``start`` = where
    its first impact should land: its stroke begins at ``start − t1``, t1 the
    realized phrase's first impact time (after stretch, range and reverse;
    a phrase without impacts begins at ``start``).  The same rounding then
    applies to that begin, so the first onset lands within half a sample of
    ``start``.  A stroke that would begin before t = 0 is an error at its note.

Between notes
    The stick waits at the previous phrase's last angle.  When the next note
    starts at another angle, a preparation is inserted at the end of the gap,
    ending exactly where the note begins.  Before the first note the stick
    waits at the program's ``rest_angle`` (the arm's home position).

Rests
    A rest holds the stick at its angle.  The move into a rest starts when the
    rest starts and must end within it; the move out of a rest may use the
    rest's remaining time.  So ``r +`` right after a note still works: the
    rest's own time carries the preparations.

Preparations
    The minimum-jerk curve ``s(u) = 10u³ − 15u⁴ + 6u⁵``: zero velocity *and*
    acceleration at both ends, so joins are smooth.  Its peak speed is
    1.875·D/T and its peak acceleration (10/√3)·D/T² for a move of D rad in T
    s, which gives the shortest feasible T under the controller's max_speed
    and max_accel.  A preparation takes ``PREP_PREFERRED_S``, or the shortest
    feasible time if that is longer, or the whole gap if that is shorter but
    still feasible; a gap shorter than feasible is an error at the later note.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .controller import Controller
from .errors import DrumcError, SourceError, Span, in_source_order, raise_collected
from .limits import ANGLE_ROUNDOFF, MAX_DURATION_S
from .physics.restore import MIN_JERK_PEAK_ACCEL, MIN_JERK_PEAK_SPEED, smoothstep
from .physics.spec import StrokeResult
from .program import PlacedRest, Program
from .realize import Phrase
from .sources import gc_paused
from .stream import Marker, MotorStream, Onsets, Owner, PieceSamples
from .transforms import rebound_speeds, restitution

# What owns a segment's samples: a note, a composed rest, a preparation, or a wait between.
SegmentKind = Literal["note", "rest", "prep", "hold"]

PREP_PREFERRED_S = 0.25  # an unhurried preparation, when the gap allows it
SAME_ANGLE = 1e-6  # rad: closer angles need no preparation (an encoder count is ~1.5e-3)
EARLY_TOLERANCE_S = 1e-9  # an anchored begin this close to 0 is float round-off, not early


@dataclass(frozen=True, slots=True)
class Segment:
    """A stretch of samples [start, stop) and the score item responsible for it."""

    start: int
    stop: int
    kind: SegmentKind
    label: str
    span: Span | None
    note: int | None = None


@dataclass(frozen=True, eq=False)
class Assembly:
    """The stream plus what safety needs to blame the right score line.

    floor: the drumhead angle, rad: the orchestra's (``Program.head``), or a
    phrase's if one strikes a higher head (a per-note override of the drum).
    """

    stream: MotorStream
    segments: tuple[Segment, ...]
    floor: float


@dataclass(slots=True)
class _Item:
    start: int
    stop: int
    first: float
    last: float
    exact_start: float
    exact_end: float
    label: str
    span: Span | None
    phrase: Phrase | None = None
    rest: PlacedRest | None = None


def min_prep_seconds(distance: float, controller: Controller) -> float:
    """Shortest minimum-jerk move of ``distance`` rad within the controller's limits."""
    d = abs(distance)
    return max(
        MIN_JERK_PEAK_SPEED * d / controller.max_speed,
        math.sqrt(MIN_JERK_PEAK_ACCEL * d / controller.max_accel),
    )


@functools.lru_cache(maxsize=1024)
def prep_curve(a: float, b: float, length: int) -> np.ndarray:
    """(length,) samples of a minimum-jerk move from ``a`` (just before) to ``b`` (last).

    Cached, since scores repeat the same moves; the array is read-only.
    """
    u = np.arange(1, length + 1) / length
    curve = a + (b - a) * smoothstep(u)
    curve.flags.writeable = False
    return curve


def assemble(phrases: tuple[Phrase, ...], program: Program) -> Assembly:
    """Lay out ``phrases`` and ``program.rests`` on the sample grid (see module doc)."""
    with gc_paused():
        return _assemble(phrases, program)


def _assemble(phrases: tuple[Phrase, ...], program: Program) -> Assembly:
    rate = program.controller.rate
    early: list[DrumcError] = []
    items = _items(phrases, program.rests, rate, early)
    if not items and not early:
        raise SourceError(
            "the score has no notes or rests: there is nothing to play",
            Span(program.source, 1, 1),
            hint="add a note, e.g. `i 0s single`",
        )
    items, errors = _resolve_overlaps(items, rate)
    errors = early + errors
    # One arm of a kit strikes drums at several heights: its floor is the lowest head.
    floor = program.head
    if program.arm is None:
        floor = max([program.head] + [p.result.floor for p in phrases])
    return _Builder(program, errors).run(items, floor)


def stroke_begin(phrase: Phrase) -> float:
    """Where ``phrase``'s stroke begins, s: its note's start, less the time of its main
    hit (the first impact, or the stroke's ``main_hit``) when impact-anchored."""
    note, times = phrase.note, phrase.result.impact_times
    if note.anchor == "impact" and len(times):
        return note.start - float(times[main_hit_index(note, len(times))])
    return note.start


def main_hit_index(note, impacts: int) -> int:
    """Index of the impact ``note`` lands on among its stroke's ``impacts``, counted as
    played (reversed too); the last one if it has fewer."""
    return min(getattr(note.spec, "main_hit", 1), impacts) - 1


def _items(phrases, rests, rate: int, errors: list[DrumcError]) -> list[_Item]:
    """Notes and rests on the sample grid; a stroke beginning before t = 0 goes to ``errors``."""
    items = []
    for ph in phrases:
        if ph.result.rate != rate:
            raise DrumcError(
                f"'{ph.note.stroke}' was realized at {ph.result.rate} Hz for a "
                f"{rate} Hz stream (realize samples every stroke at the controller rate)"
            )
        begin = stroke_begin(ph)
        if begin < -EARLY_TOLERANCE_S:
            errors.append(_early_error(ph, begin))
            continue
        start = max(0, int(round(begin * rate)))
        angles = ph.result.angles
        items.append(
            _Item(
                start,
                start + len(angles),
                float(angles[0]),
                float(angles[-1]),
                begin,
                begin + len(angles) / rate,
                ph.note.stroke,
                ph.note.span,
                phrase=ph,
            )
        )
    for rest in rests:
        start, stop = int(round(rest.start * rate)), int(round((rest.start + rest.duration) * rate))
        items.append(
            _Item(
                start,
                stop,
                rest.angle,
                rest.angle,
                rest.start,
                rest.start + rest.duration,
                "rest",
                rest.span,
                rest=rest,
            )
        )
    items.sort(key=lambda it: (it.start, it.rest is not None))
    return items


def _early_error(phrase: Phrase, begin: float) -> SourceError:
    note = phrase.note
    return SourceError(
        f"'{note.stroke}' is anchored at its impact at {note.start:.4f} s, but its drop "
        f"would start {-begin:.4f} s before the score",
        note.span,
        hint=f"place it at {note.start - begin:.4f} s or later, or give it anchor=start",
    )


def _resolve_overlaps(items: list[_Item], rate: int) -> tuple[list[_Item], list[DrumcError]]:
    """Trim one-sample rounding overlaps; leave out (and report) real ones.

    An item is checked against the one just before it and against the last
    item kept; leaving out an overlapping item lets the rest of the score be
    assembled, so its too-short gaps are reported in the same run.
    """
    errors: list[DrumcError] = []
    kept = items[:1]
    for prev, item in zip(items, items[1:], strict=False):
        for other in (prev, kept[-1]):
            if item.start < other.stop and not _trim_rounding(other, item, rate):
                errors.append(_overlap_error(item, other))
                break
        else:
            kept.append(item)
    return kept, errors


def _trim_rounding(prev: _Item, item: _Item, rate: int) -> bool:
    """Absorb an overlap made by rounding alone by shortening ``prev``'s phrase."""
    if item.exact_start < prev.exact_end - 0.5 / rate or prev.phrase is None:
        return False
    prev.stop = item.start
    prev.last = float(prev.phrase.result.angles[prev.stop - prev.start - 1])
    return True


def _lead(item: _Item) -> float:
    """How long before its position an item's samples begin (t1 for an impact-anchored note)."""
    return item.phrase.note.start - item.exact_start if item.phrase is not None else 0.0


def _overlap_error(item: _Item, prev: _Item) -> SourceError:
    lead = _lead(item)
    where = f"at {item.exact_start:.4f} s"
    if lead:
        where = f"(its stroke begins {where}, {lead:.4f} s before its impact)"
    return SourceError(
        f"'{item.label}' {where} overlaps '{prev.label}', which "
        f"lasts until {prev.exact_end:.4f} s: one stick plays one stroke at a time",
        item.span,
        hint=f"start it at {prev.exact_end + lead:.4f} s or later" + ("" if lead else " ('+')"),
    )


class _Builder:
    """Walks the sorted items once, appending sample pieces and segments."""

    def __init__(self, program: Program, errors: list[DrumcError]):
        self.program = program
        self.controller = program.controller
        self.rate = self.controller.rate
        # The plan, not the samples: each piece is a held angle or a shared array.
        self.pieces: list[np.ndarray | float] = []
        self.grip_pieces: list[np.ndarray | None] = []  # None: no thumb force there
        self.segments: list[Segment] = []
        self.onsets = _OnsetColumns()
        self.markers: list[Marker] = []
        self.errors = errors
        # Keyed by id(); the result is stored alongside so the id stays valid.
        self.impact_lists: dict[int, tuple[StrokeResult, tuple]] = {}
        self.pos = 0
        self.angle = program.rest_angle
        self.free_from = 0  # earliest sample a preparation may start
        self.owner: tuple[str, Span | None] = ("start", None)

    def run(self, items: list[_Item], floor: float) -> Assembly:
        limit = int(MAX_DURATION_S * self.rate)
        for item in items:
            if item.stop > limit:
                self.errors.append(
                    SourceError(
                        f"'{item.label}' ends at {item.exact_end:.1f} s, beyond the "
                        f"{MAX_DURATION_S / 3600:g}-hour limit of a stream",
                        item.span,
                    )
                )
                break
            self._place(item)
        raise_collected(in_source_order(self.errors))
        return self._finish(max((it.stop for it in items), default=0), floor)

    def _place(self, item: _Item) -> None:
        if self.owner[0] == "start":
            self.owner = (item.label, item.span)
        needs_move = abs(item.first - self.angle) > SAME_ANGLE
        if item.rest is not None:
            moved = self._prep_into_rest(item) if needs_move else 0
            self._hold_until(item.start, self.angle)
            self._emit_rest(item)
            self.free_from = item.start + moved
        else:
            if needs_move:
                self._prep_into_note(item)
            self._hold_until(item.start, self.angle)
            self._emit_note(item)
            self.free_from = item.stop
        self.angle = item.last

    def _prep_length(self, item: _Item, window_start: int, window_end: int) -> int | None:
        available = window_end - window_start
        need = math.ceil(min_prep_seconds(item.first - self.angle, self.controller) * self.rate)
        if need > available:
            ms, c = 1000 / self.rate, self.controller
            self.errors.append(
                SourceError(
                    f"not enough time to prepare '{item.label}': moving the stick from "
                    f"{self.angle:.4f} to {item.first:.4f} rad needs at least {need * ms:g} ms "
                    f"within the controller's limits (max_speed {c.max_speed:g} rad/s, "
                    f"max_accel {c.max_accel:g} rad/s²), but only "
                    f"{max(available, 0) * ms:g} ms are free",
                    item.span,
                    hint=self._gap_hint(item, (window_start + need) / self.rate),
                )
            )
            return None
        return max(need, min(available, int(round(PREP_PREFERRED_S * self.rate))))

    @staticmethod
    def _gap_hint(item: _Item, earliest: float) -> str:
        if item.rest is not None:
            return f"make the rest last until {earliest:.3f} s or later"
        return (
            f"start it at {earliest + _lead(item):.3f} s or later, shorten the note before it, "
            "or compose a rest"
        )

    def _prep_into_note(self, item: _Item) -> None:
        length = self._prep_length(item, max(self.free_from, self.pos), item.start)
        if length is None:
            self.angle = item.first  # report once, not again at every later note
            return
        self._hold_until(item.start - length, self.angle)
        self._emit_prep(item, length)

    def _prep_into_rest(self, item: _Item) -> int:
        start = max(self.pos, item.start)
        length = self._prep_length(item, start, item.stop)
        if length is None:
            self.angle = item.first
            return 0
        self._hold_until(start, self.angle)
        self._emit_prep(item, length)
        return self.pos - item.start

    def _hold_until(self, stop: int, angle: float) -> None:
        if stop > self.pos:
            self._append(float(angle), "hold", *self.owner, length=stop - self.pos)

    def _emit_prep(self, item: _Item, length: int) -> None:
        self.markers.append(
            Marker(
                self.pos / self.rate,
                f"prep {item.label}",
                "prep",
                self._note_index(item),
                item.span,
            )
        )
        self._append(
            prep_curve(self.angle, item.first, length),
            "prep",
            item.label,
            item.span,
            self._note_index(item),
        )
        self.angle = item.first

    def _emit_rest(self, item: _Item) -> None:
        # The hold itself is laid down lazily: the next preparation may use its tail.
        self.markers.append(Marker(item.start / self.rate, "rest", "rest", None, item.span))
        self.owner = (item.label, item.span)

    def _emit_note(self, item: _Item) -> None:
        assert item.phrase is not None  # an item is a rest or a note, and _place saw no rest
        note = item.phrase.note
        result = item.phrase.result
        length = item.stop - item.start
        t0 = item.start / self.rate
        self.markers.append(Marker(t0, note.stroke, "note", note.index, note.span))
        if len(result.impact_times):
            kit_drum = (note.arm, note.drum, result.floor) if note.arm else (None, None, None)
            self.onsets.add(t0, length / self.rate, self._impacts(result), note, kit_drum)
        self._append(
            result.angles[:length], "note", note.stroke, note.span, note.index, result.grip[:length]
        )
        self.owner = (note.stroke, note.span)

    def _impacts(self, result) -> tuple[np.ndarray, ...]:
        """(times, speeds, rebounds, c) of a phrase's impacts, once per distinct phrase."""
        key = id(result)
        if key not in self.impact_lists:
            columns = (result.impact_times, result.impact_speeds, rebound_speeds(result))
            self.impact_lists[key] = (result, (*columns, restitution(result)))
        return self.impact_lists[key][1]

    @staticmethod
    def _note_index(item: _Item) -> int | None:
        return item.phrase.note.index if item.phrase is not None else None

    def _append(
        self,
        samples: np.ndarray | float,
        kind: SegmentKind,
        label: str,
        span: Span | None,
        note: int | None = None,
        grip: np.ndarray | None = None,
        length: int | None = None,
    ) -> None:
        """A piece: ``samples`` (an array, or a float held for ``length`` samples)."""
        stop = self.pos + (len(samples) if isinstance(samples, np.ndarray) else length or 0)
        self.pieces.append(samples)
        self.grip_pieces.append(grip)
        self.segments.append(Segment(self.pos, stop, kind, label, span, note))
        self.pos = stop

    def _finish(self, end: int, floor: float) -> Assembly:
        self._hold_until(end, self.angle)
        # The samples stay a plan (blocks are produced on demand); float round-off that
        # leaves a resting sample a hair below the head is lifted onto it when read, so
        # no written sample, binary or text, lies below it.
        samples = PieceSamples(
            np.array([s.start for s in self.segments], dtype=np.int64),
            tuple(self.pieces),
            tuple(self.grip_pieces),
            self.pos,
            floor,
            ANGLE_ROUNDOFF,
        )
        stream = MotorStream(
            name=self.program.name,
            angles=samples,
            onsets=self.onsets.table(),
            markers=tuple(self.markers),
            controller=self.controller,
            tempo_map=self.program.tempo_map,
            source=self.program.source,
            head=floor,
        )
        return Assembly(stream, tuple(self.segments), floor)


class _OnsetColumns:
    """The impacts of the notes laid so far, a few arrays per note (see ``Onsets``)."""

    def __init__(self):
        self.parts: list[tuple[np.ndarray, ...]] = []
        self.owners: list[Owner] = []

    def add(self, t0: float, end: float, impacts: tuple[np.ndarray, ...], note, kit_drum) -> None:
        """The impacts of ``note``'s phrase (``_Builder._impacts``) before ``end`` s into it;
        ``kit_drum``: (arm, drum, head angle) on a kit, else (None, None, None)."""
        times, speeds, rebounds, c = impacts
        k = int(np.searchsorted(times, end, side="left"))
        if not k:
            return
        owner = len(self.owners)
        self.owners.append((note.stroke, note.span, *kit_drum))
        self.parts.append(
            (
                t0 + times[:k],
                speeds[:k],
                rebounds[:k],
                np.full(k, c),
                np.full(k, note.index),
                np.full(k, owner),
            )
        )

    def table(self) -> Onsets:
        if not self.parts:
            return Onsets([], [], [], [], [], [], ())
        columns = zip(*self.parts, strict=True)
        times, speeds, rebounds, c, notes, owner = (np.concatenate(col) for col in columns)
        return Onsets(times, speeds, notes, rebounds, c, owner, self.owners)
