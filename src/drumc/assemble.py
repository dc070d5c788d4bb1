"""Assemble: realized phrases, rests and moves → one MotorStream.

Time grid
    A note's samples begin at sample ``round(begin · rate)`` (numpy's
    round-half-to-even), ``begin`` its position (or, anchored at its impact,
    its position less its first impact time t1: see ``drumc.items``), and last as many samples as
    its realized phrase unless the next note cuts them short.  Its onsets are
    at ``begin_sample / rate + t_impact``: impact times keep their sub-sample
    precision relative to the samples the arm actually plays.

Notes in order, tails that give way
    Notes and rests are taken in the order of their positions.  Between two
    notes the stick needs a move from where the first leaves it to where the
    second begins (``drumc.tails``: a quintic matching angle, velocity and
    acceleration at both ends).  When the first note's samples are over in
    time, the stick waits at its last angle and the move takes
    ``PREP_PREFERRED_S`` (or the shortest that fits, if longer, or the whole
    gap, if shorter but enough), ending where the next stroke begins.  When
    they are not — bounces or a restore still going — the first stroke is cut
    at the latest sample from which a move can still bring the stick to the
    next stroke's start within the controller's limits, mid-flight or resting
    on the head, but never before its anchor impact.  A note with ``ring``
    (or every note under ``tails ring``) is never cut.  Only when no cut
    works is it an error, at the later note, saying how many ms it is short.

Rests
    A rest holds the stick at its angle.  The move into a rest starts when the
    rest starts (a note still sounding there is cut, the same way) and must
    end within it; the move out of a rest may use the rest's remaining time.
    Before the first note the stick waits at the program's ``rest_angle``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from . import memo
from .errors import DrumcError, SourceError, Span, in_source_order, raise_collected
from .items import Item, items_of
from .limits import ANGLE_ROUNDOFF, MAX_DURATION_S
from .physics.spec import StrokeResult
from .program import Program
from .realize import Phrase
from .records import maker
from .shortfall import rest_cuts_in, rest_too_short, short_of_time
from .sources import gc_paused
from .stream import Marker, MotorStream, Onsets, Owner, PieceSamples
from .tails import Envelope, cut_point, cut_to_hold, join, shortest_join
from .transforms import rebound_speeds, restitution

# What owns a segment's samples: a note, a composed rest, a preparation, or a wait between.
SegmentKind = Literal["note", "rest", "prep", "hold"]

PREP_PREFERRED_S = 0.25  # an unhurried preparation, when the gap allows it
SAME_ANGLE = 1e-6  # rad: closer angles need no preparation (an encoder count is ~1.5e-3)
_UNKNOWN = object()  # not in _Builder.moves yet (None there is an answer: no move fits)


@dataclass(frozen=True, slots=True)
class Segment:
    """A stretch of samples [start, stop) and the score item responsible for it."""

    start: int
    stop: int
    kind: SegmentKind
    label: str
    span: Span | None
    note: int | None = None


_new_segment, _new_marker = maker(Segment), maker(Marker)  # every field, in order


@dataclass(frozen=True, eq=False)
class Assembly:
    """The stream plus what safety needs to blame the right score line.

    floor: the drumhead angle, rad: the orchestra's (``Program.head``), or a
    phrase's if one strikes a higher head (a per-note override of the drum).
    """

    stream: MotorStream
    segments: tuple[Segment, ...]
    floor: float


def assemble(phrases: tuple[Phrase, ...], program: Program) -> Assembly:
    """Lay out ``phrases`` and ``program.rests`` on the sample grid (see module doc)."""
    with gc_paused():
        return _assemble(phrases, program)


def _assemble(phrases: tuple[Phrase, ...], program: Program) -> Assembly:
    rate = program.controller.rate
    errors: list[DrumcError] = []
    items = items_of(phrases, program, errors)
    if not items and not errors:
        raise SourceError(
            "the score has no notes or rests: there is nothing to play",
            Span(program.source, 1, 1),
            hint="add a note, e.g. `i 0s single`",
        )
    # One arm of a kit strikes drums at several heights: its floor is the lowest head.
    floor = program.head
    if program.arm is None:
        floor = max([program.head] + [p.result.floor for p in phrases])
    return _Builder(program, errors, Envelope.of(program.controller, floor)).run(items, floor, rate)


class _Builder:
    """Walks the sorted items once, appending sample pieces and segments.

    A note's samples are written when the item after it is placed (or at the
    end): only then is it known whether its tail must give way, and where.
    """

    def __init__(self, program: Program, errors: list[DrumcError], env: Envelope):
        self.program = program
        self.controller = program.controller
        self.rate = self.controller.rate
        self.env = env
        # The plan, not the samples: each piece is a held angle or a shared array.
        self.pieces: list[np.ndarray | float] = []
        self.grip_pieces: list[np.ndarray | None] = []  # None: no thumb force there
        self.segments: list[Segment] = []
        self.onsets = _OnsetColumns()
        self.markers: list[Marker] = []
        self.errors = errors
        # Keyed by id(); the result is stored alongside so the id stays valid.
        self.impact_lists: dict[int, tuple[StrokeResult, tuple]] = {}
        self.heads: dict[int, tuple[StrokeResult, np.ndarray, bytes, float, float]] = {}
        self.pos = 0
        self.angle = program.rest_angle
        self.free_from = 0  # earliest sample a preparation may start
        self.owner: tuple[str, Span | None] = ("start", None)
        self.pending: Item | None = None  # the note sounding now, its samples not yet written
        self.rest: Item | None = None  # the rest the stick holds, if it holds one
        self.moves: dict[tuple, object] = {}  # cuts and move lengths, per distinct situation
        self.preferred = int(round(PREP_PREFERRED_S * self.rate))

    def run(self, items: list[Item], floor: float, rate: int) -> Assembly:
        limit = int(MAX_DURATION_S * rate)
        for item in items:
            if item.stop > limit:
                self.errors.append(
                    SourceError(
                        f"'{item.label}' ends {item.stop / rate:.1f} s into the stream, beyond "
                        f"the {MAX_DURATION_S / 3600:g}-hour limit of a stream",
                        item.span,
                    )
                )
                break
            self._place(item)
        if self.pending is not None:
            self._emit_note(self.pending, len(self.pending.angles))
        raise_collected(in_source_order(self.errors))
        return self._finish(max((it.stop for it in items), default=0), floor)

    def _place(self, item: Item) -> None:
        if self.owner[0] == "start":
            self.owner = (item.label, item.span)
        if item.rest is not None:
            self._into_rest(item)
            self.rest = item
        else:
            if not self._into_note(item):
                self._give_way_anyhow(item)
            self._hold_until(item.start, self.angle)
            self.pending, self.rest = item, None

    # ------------------------------------------------------------ into a note
    def _into_note(self, item: Item) -> bool:
        """Write what comes before ``item``: the note before it (cut if need be) and the move."""
        prev = self.pending
        if prev is None:
            return self._from_hold(item, max(self.free_from, self.pos))
        last = self._head(prev)[3]
        if prev.stop <= item.start:
            path = self._hold_path(item, prev.stop, last)
            if path is not None:  # prev plays whole, then the stick moves from its end
                self._emit_note(prev, len(prev.angles))
                self._hold_until(item.start - len(path), self.angle)
                self._emit_prep(item, path)
                return True
        if prev.ring:
            return False
        cut = self._cut(prev, item)
        if cut is None:
            return False
        j, path = cut
        self._emit_note(prev, j)
        self._emit_prep(item, path)
        return True

    def _from_hold(self, item: Item, window_start: int) -> bool:
        """The move from the stick waiting at ``self.angle`` to ``item``'s start."""
        path = self._hold_path(item, window_start, self.angle)
        if path is None:
            return False
        self._hold_until(item.start - len(path), self.angle)
        self._emit_prep(item, path)
        return True

    def _hold_path(self, item: Item, window_start: int, angle: float) -> np.ndarray | None:
        """The move from a stick at rest at ``angle`` that ends where ``item`` begins and
        starts no earlier than ``window_start``: unhurried if the gap allows."""
        after, head, first, _ = self._head(item)
        if abs(first - angle) <= SAME_ANGLE:
            return np.empty(0)
        need = self._shortest(angle, after, head)
        window = item.start - window_start
        if need is None or need - 1 > window:
            return None
        steps = max(need, min(window, self.preferred) + 1)
        key = ("path", angle, head, steps)
        path = self.moves.get(key, _UNKNOWN)
        if path is _UNKNOWN:

            def search() -> np.ndarray | None:
                rest = np.full(3, angle)
                found = join(rest, after, steps, self.env)
                return found if found is not None else join(rest, after, need, self.env)

            path = self.moves[key] = self._lasting(key, search)
        return path  # type: ignore[return-value]

    def _head(self, item: Item) -> tuple[np.ndarray, bytes, float, float]:
        """``item``'s first three samples, their bytes (a key of ``moves``), its first and
        last angle: once per distinct phrase, for thousands of notes begin the same way."""
        if item.phrase is None:
            after = item.angles[:3]
            return after, after.tobytes(), float(after[0]), float(after[-1])
        result = item.phrase.result
        known = self.heads.get(id(result))
        if known is None:
            after = result.angles[:3]
            ends = float(after[0]), float(result.angles[-1])
            known = self.heads[id(result)] = (result, after, after.tobytes(), *ends)
        return known[1:]

    def _shortest(self, angle: float, after: np.ndarray, head: bytes | None = None) -> int | None:
        key = ("need", angle, after.tobytes() if head is None else head)
        need = self.moves.get(key, _UNKNOWN)
        if need is _UNKNOWN:
            search = functools.partial(shortest_join, np.full(3, angle), after, self.env)
            need = self.moves[key] = self._lasting(key, search)
        return need  # type: ignore[return-value]

    def _lasting(self, key: tuple, search: Callable[[], Any]) -> Any:
        """``search()``, a move from a resting stick that depends on ``key`` and the
        envelope alone: in a watch session kept from build to build (``drumc.memo``)."""
        if memo.ACTIVE is None:
            return search()
        return memo.ACTIVE.get(("move", self.env, key), search)

    def _cut(self, prev: Item, item: Item) -> tuple[int, np.ndarray] | None:
        """Where ``prev`` gives way to ``item`` and the move from there (see ``drumc.tails``)."""
        assert prev.phrase is not None
        result = prev.phrase.result
        after, head, _, _ = self._head(item)
        key = ("cut", id(result), prev.keep, item.start - prev.start, head)
        if key not in self.moves:
            impacts = result.impact_times * self.rate
            stop = item.start - prev.start
            self.moves[key] = cut_point(result.angles, impacts, prev.keep, stop, after, self.env)
        return self.moves[key]  # type: ignore[return-value]

    def _give_way_anyhow(self, item: Item) -> None:
        """Report why ``item`` cannot be reached, then write on as if it could (so the
        later notes are still checked)."""
        self.errors.append(short_of_time(self, item))
        prev = self.pending
        if prev is not None:
            self._emit_note(prev, max(0, min(len(prev.angles), item.start - prev.start)))
        self.pending = None
        self.angle = item.first

    # ------------------------------------------------------------ into a rest
    def _into_rest(self, item: Item) -> None:
        assert item.rest is not None
        prev, angle = self.pending, item.rest.angle
        moved = False
        if prev is not None:
            if prev.stop <= item.start:
                self._emit_note(prev, len(prev.angles))
            else:
                moved = self._cut_into_rest(prev, item)
        if not moved and abs(angle - self.angle) > SAME_ANGLE:
            self._prep_into_rest(item)
        self._hold_until(item.start, self.angle)
        self.markers.append(Marker(item.start / self.rate, "rest", "rest", None, item.span))
        self.owner = (item.label, item.span)
        self.free_from = max(self.pos, item.start)
        # A rest beyond the envelope was refused; the next move is judged from where
        # the stick could be, so the refusal is not reported again at the next item.
        self.angle = min(max(angle, self.env.low), self.env.high)

    def _cut_into_rest(self, prev: Item, item: Item) -> bool:
        """Cut ``prev`` where the rest begins (or just before) and move into the rest."""
        assert prev.phrase is not None and item.rest is not None
        result = prev.phrase.result
        cut = None
        if not prev.ring:
            impacts = result.impact_times * self.rate
            latest, limit = item.start - prev.start, item.stop - prev.start
            cut = cut_to_hold(
                result.angles, impacts, prev.keep, latest, limit, item.rest.angle, self.env
            )
        if cut is None:
            self.errors.append(rest_cuts_in(self, prev, item))
            self._emit_note(prev, max(0, min(len(prev.angles), item.start - prev.start)))
            self.angle = item.rest.angle
            return True
        j, path = cut
        self._emit_note(prev, j)
        self._emit_prep(item, path)
        self.angle = item.rest.angle
        return True

    def _prep_into_rest(self, item: Item) -> None:
        assert item.rest is not None
        start = max(self.pos, item.start)
        hold = item.angles[:3]
        need = self._shortest(self.angle, hold)
        room = item.stop - start
        if need is None or need - 1 > room:
            self.errors.append(rest_too_short(self, item, need))
            self.angle = item.rest.angle
            return
        steps = max(need, min(room, self.preferred) + 1)
        rest = np.full(3, self.angle)
        path = join(rest, hold, steps, self.env)
        if path is None:
            path = join(rest, hold, need, self.env)
        assert path is not None  # the shortest move fits
        self._hold_until(start, self.angle)
        self._emit_prep(item, path)
        self.angle = item.rest.angle

    # ------------------------------------------------------------ writing
    def _hold_until(self, stop: int, angle: float) -> None:
        if stop > self.pos:
            self._append(float(angle), "hold", *self.owner, length=stop - self.pos)

    def _emit_prep(self, item: Item, path: np.ndarray) -> None:
        if not len(path):
            return
        self.markers.append(
            Marker(
                self.pos / self.rate,
                f"prep {item.label}",
                "prep",
                self._note_index(item),
                item.span,
            )
        )
        self._append(path, "prep", item.label, item.span, self._note_index(item))
        self.angle = self._head(item)[2]  # item.first

    def _emit_note(self, item: Item, length: int) -> None:
        """Write the first ``length`` samples of ``item``'s phrase (all, unless cut)."""
        assert item.phrase is not None  # an item is a rest or a note, and _place saw no rest
        self.pending = None
        note = item.phrase.note
        result = item.phrase.result
        t0 = item.start / self.rate
        self.markers.append(_new_marker(t0, note.stroke, "note", note.index, note.span))
        if len(result.impact_times):
            kit_drum = (note.arm, note.drum, result.floor) if note.arm else (None, None, None)
            self.onsets.add(t0, length / self.rate, self._impacts(result), note, kit_drum)
        if length:
            # The phrase's own arrays, shared by every note that plays it (no view per note):
            # the piece is its first ``length`` samples.
            self._append(
                result.angles, "note", note.stroke, note.span, note.index, result.grip, length
            )
            self.angle = float(result.angles[length - 1])
        self.owner = (note.stroke, note.span)
        self.free_from = self.pos

    def _impacts(self, result) -> tuple[np.ndarray, ...]:
        """(times, speeds, rebounds, c) of a phrase's impacts, once per distinct phrase."""
        key = id(result)
        if key not in self.impact_lists:
            columns = (result.impact_times, result.impact_speeds, rebound_speeds(result))
            self.impact_lists[key] = (result, (*columns, restitution(result)))
        return self.impact_lists[key][1]

    @staticmethod
    def _note_index(item: Item) -> int | None:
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
        """A piece: the first ``length`` of ``samples`` (an array, all of it by default),
        or a float held for ``length`` samples."""
        if length is None:
            assert isinstance(samples, np.ndarray)  # a held float always comes with its length
            length = len(samples)
        stop = self.pos + length
        self.pieces.append(samples)
        self.grip_pieces.append(grip)
        self.segments.append(_new_segment(self.pos, stop, kind, label, span, note))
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
    """The impacts of the notes laid so far (see ``Onsets``).

    A note adds a tuple of scalars and its phrase's own impact columns (shared by
    every note of that phrase): no array per note, which would cost ~1 KB of
    array headers each, some 15 MB for a four-hour piece.  ``table`` joins them
    a chunk of notes at a time, so the slices it makes stay few.
    """

    CHUNK = 8192  # notes joined at a time

    def __init__(self):
        # Per note: (t0, k, c, note index, owner, times, speeds, rebounds).
        self.parts: list[tuple] = []
        self.owners: list[Owner] = []
        self.counts: dict[tuple[int, float], int] = {}  # (phrase's times, end) → impacts

    def add(self, t0: float, end: float, impacts: tuple[np.ndarray, ...], note, kit_drum) -> None:
        """The impacts of ``note``'s phrase (``_Builder._impacts``) before ``end`` s into it;
        ``kit_drum``: (arm, drum, head angle) on a kit, else (None, None, None)."""
        times, speeds, rebounds, c = impacts
        key = (id(times), end)  # notes of one phrase are mostly cut alike, or not at all
        k = self.counts.get(key)
        if k is None:
            k = self.counts[key] = int(np.searchsorted(times, end, side="left"))
        if not k:
            return
        owner = len(self.owners)
        self.owners.append((note.stroke, note.span, *kit_drum))
        self.parts.append((t0, k, c, note.index, owner, times, speeds, rebounds))

    def table(self) -> Onsets:
        parts, self.parts = self.parts, []
        if not parts:
            return Onsets([], [], [], [], [], [], ())
        n = len(parts)
        counts = np.fromiter((p[1] for p in parts), np.int64, n)

        def scalar(i: int, kind: type) -> np.ndarray:  # a per-note value, once per impact
            return np.repeat(np.fromiter((p[i] for p in parts), kind, n), counts)

        t0, c = scalar(0, float), scalar(2, float)
        notes, owner = scalar(3, np.int64), scalar(4, np.int64)
        columns = [np.empty(int(counts.sum())) for _ in range(3)]  # times, speeds, rebounds
        pos = 0
        for lo in range(0, n, self.CHUNK):
            chunk = parts[lo : lo + self.CHUNK]
            m = int(counts[lo : lo + self.CHUNK].sum())
            for column, field in zip(columns, (5, 6, 7), strict=True):
                column[pos : pos + m] = np.concatenate([p[field][: p[1]] for p in chunk])
            pos += m
        times, speeds, rebounds = columns
        times += t0  # t0 + t, as each note adds
        return Onsets(times, speeds, notes, rebounds, c, owner, self.owners)
