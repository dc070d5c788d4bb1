"""Placement: a resolved score → every note and rest at an exact time (a Program).

Events are laid out in order with a cursor holding the previous event's start
and end.  ``+`` starts at the previous end, ``^+x`` at the previous start plus
x; offsets in beats are added on the beat axis of the tempo map (so ``+1b``
after a note that ends mid-ramp lasts one beat at the ramp's tempo there).

A motif is laid out at its start as if it were the score, then transformed as
a whole: ``stretch=k`` scales every onset offset and duration by k around the
motif's start (augmentation, diminution); ``reverse`` mirrors the phrase in
time (retrograde) — each event moves to ``L − (offset + duration)`` for the
phrase length L, and each note is itself reversed; ``dur=D`` is the stretch
that makes the phrase last D.  A repeat lays out its
body ``count`` times, each pass starting where the last one ended (or every
``every=`` after the previous pass's start).

Clocks and anchors
    Each event counts on a clock: bars and beats when its position is written
    so (``3:2``, ``1b``, ``+1/2b``), seconds when written in s, ms or smp (or a
    bare number); ``+``, ``^+`` and a bare ``0`` count on the clock of the
    event before them in their block, and a motif or repeat body starts on the
    clock of the line that places it (the top level starts in seconds).  A
    note left at the default anchor (``auto``) is anchored at its first impact
    on the metric clock — it hits where it is written — and at its start in
    seconds, as in the thesis.  A reversed note (a retrograde stroke has no
    drop to land: its bounces grow out of the head) is anchored at its start
    unless it says ``anchor=impact``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from .errors import (
    DrumcError,
    ParameterError,
    SourceError,
    Span,
    in_source_order,
    raise_collected,
)
from .lang.score import Event, ResolvedScore, RNote, RPlay, RRepeat, RRest, When
from .limits import MAX_DURATION_S, MAX_STRETCH, MIN_STRETCH, check_stretch
from .models import drumhead
from .program import Anchor, PlacedNote, PlacedRest, Program
from .records import maker

_new_placed = maker(PlacedNote)  # every field in order: index, start, stroke, spec, …


@dataclass(slots=True)
class _Item:
    """A laid-out event: note or rest, with its start and duration in s."""

    start: float
    duration: float
    event: RNote | RRest
    stretch: float = 1.0
    reverse: bool = False
    metric: bool = False  # placed on the bar-and-beat clock (resolves the ``auto`` anchor)


class _Cursor:
    def __init__(self, start: float, beat0: float, metric: bool = False):
        self.origin = start  # block start, s
        self.beat0 = beat0  # beats that absolute beat offsets count from
        self.prev_start = start
        self.prev_end = start
        self.metric = metric  # the clock of the previous event (or of the block's line)


def place(score: ResolvedScore) -> Program:
    """Lay out a resolved score: notes sorted by start (ties keep score order).

    Every placement error of the score is reported together: an event that
    cannot be placed is left out and the layout goes on without it.
    """
    placer = _Placer(score)
    items = placer.block(score.events, _Cursor(0.0, 0.0))
    raise_collected(in_source_order(placer.errors))
    notes: list[PlacedNote] = []
    rests: list[PlacedRest] = []
    for item in sorted(items, key=lambda it: it.start):
        if isinstance(item.event, RNote):
            notes.append(placer.note(item, item.event, len(notes)))
        else:
            rests.append(placer.rest(item, item.event))
    return Program(
        score.name,
        score.source,
        tuple(notes),
        tuple(rests),
        score.controller,
        score.tempo_map,
        score.home,
        orchestra_head(score),
        sources=(score.source, *score.includes, *score.orchestra.files),
        dynamics=score.dynamics,
        kit=score.orchestra.kit,
        sticking=score.sticking,
        metric=score.metric,
        pre_roll=score.pre_roll,
        motifs=tuple(score.motifs),
    )


def orchestra_head(score: ResolvedScore) -> float:
    """The highest drumhead angle among the orchestra's strokes: the stream's floor."""
    return max(map(drumhead, score.orchestra.strokes.values()), default=-math.inf)


class _Placer:
    def __init__(self, score: ResolvedScore):
        self.score = score
        self.tm = score.tempo_map
        self.errors: list[DrumcError] = []
        self._reported: set[tuple | None] = set()

    def fail(self, message: str, span: Span | None) -> None:
        """Record an error once per source position (motifs and repeats revisit lines)."""
        key = None if span is None else (span.file, span.line, span.column)
        if key is None or key not in self._reported:
            self._reported.add(key)
            self.errors.append(SourceError(message, span))

    # ------------------------------------------------------------ times
    def _after(self, base: float, unit: str, value: float) -> float:
        if unit == "b":
            return float(self.tm.seconds(self.tm.beats(base) + value))
        return base + value

    def start(self, when: When, cur: _Cursor) -> float:
        if when.kind == "after_end":
            return self._after(cur.prev_end, when.unit, when.value)
        if when.kind == "after_start":
            return self._after(cur.prev_start, when.unit, when.value)
        if when.unit == "b":
            beat0 = 0.0 if when.top else cur.beat0
            return float(self.tm.seconds(beat0 + when.value))
        return cur.origin + when.value

    def length(self, start: float, duration: tuple[str, float]) -> float:
        unit, value = duration
        return self._after(start, unit, value) - start if unit == "b" else value

    def stretch_ok(self, stretch: float, span: Span | None) -> bool:
        """Whether the stretch a ``dur=`` asks for is allowed; if not, the error is recorded."""
        try:
            check_stretch(stretch, "stretch")
        except ParameterError:
            bounds = f"[{MIN_STRETCH:g}, {MAX_STRETCH:g}]"
            self.fail(f"dur= asks for a stretch of {stretch:g}, outside {bounds}", span)
            return False
        return True

    # ------------------------------------------------------------ layout
    def block(self, events: Iterable[Event], cur: _Cursor) -> list[_Item]:
        items: list[_Item] = []
        for ev in events:
            start = self.start(ev.when, cur)
            if start > MAX_DURATION_S:
                self.fail(
                    f"this event starts at {start:.6g} s, beyond the {MAX_DURATION_S / 3600:g} h "
                    "limit of a score",
                    ev.span,
                )
                continue
            cur.metric = cur.metric if ev.when.inherits else ev.when.unit == "b"
            new = self.event(ev, start, cur.metric)
            items.extend(new)
            cur.prev_start = start
            cur.prev_end = max([start] + [it.start + it.duration for it in new])
        return items

    def event(self, ev: Event, start: float, metric: bool) -> list[_Item]:
        """The items ``ev`` lays out from ``start`` on its clock, through ``LAYOUTS``."""
        layout = LAYOUTS.get(type(ev))
        if layout is None:
            raise SourceError(f"cannot place a {type(ev).__name__}", getattr(ev, "span", None))
        return layout(self, ev, start, metric)

    def note_items(self, ev: RNote, start: float, metric: bool) -> list[_Item]:
        stretch = ev.stretch
        natural = ev.spec.length_samples / ev.spec.rate
        if ev.dur is not None:
            stretch = self.length(start, ev.dur) / natural
            if not self.stretch_ok(stretch, ev.span):
                return []
        # shift= moves the note in clock time, off the grid its position is on.
        return [_Item(start + ev.shift, natural * stretch, ev, stretch, ev.reverse, metric)]

    def rest_items(self, ev: RRest, start: float, metric: bool) -> list[_Item]:
        return [_Item(start, self.length(start, ev.duration), ev)]

    def _sub(self, body: Iterable[Event], start: float, metric: bool) -> list[_Item]:
        return self.block(body, _Cursor(start, float(self.tm.beats(start)), metric))

    def play(self, ev: RPlay, start: float, metric: bool) -> list[_Item]:
        items = self._sub(self.score.motifs[ev.motif], start, metric)
        k = ev.stretch
        if ev.dur is not None:
            length = max((it.start + it.duration for it in items), default=start) - start
            k = self.length(start, ev.dur) / length if length > 0 else 1.0
            if not self.stretch_ok(k, ev.span):
                return []
        for it in items:
            it.start = start + (it.start - start) * k
            it.duration *= k
            it.stretch *= k
        if ev.reverse:
            end = max((it.start + it.duration for it in items), default=start)
            for it in items:
                it.start = start + (end - (it.start + it.duration))
                it.reverse = not it.reverse
        return items

    def repeat(self, ev: RRepeat, start: float, metric: bool) -> list[_Item]:
        items: list[_Item] = []
        origin = start
        for _ in range(ev.count):
            reported = len(self.errors)
            new = self._sub(ev.body, origin, metric)
            if len(self.errors) > reported:
                break  # the body's own error says it; later passes would repeat it
            items.extend(new)
            end = max([origin] + [it.start + it.duration for it in new])
            nxt = self._after(origin, *ev.every) if ev.every else end
            if nxt <= origin:
                self.fail("a repeat body must take time (or give every=)", ev.span)
                break
            if nxt > MAX_DURATION_S:
                self.fail(
                    f"this repeat runs past the {MAX_DURATION_S / 3600:g} h limit of a score",
                    ev.span,
                )
                break
            origin = nxt
        return items

    # ------------------------------------------------------------ output
    def note(self, item: _Item, ev: RNote, index: int) -> PlacedNote:
        return _new_placed(
            index,
            item.start,
            ev.stroke,
            ev.spec,
            item.stretch,
            ev.range,
            item.reverse,
            float(self.tm.beats(item.start)),
            ev.span,
            _anchor(ev, item.metric and not item.reverse),
            ev.dynamic,
            ev.ornament,
            ev.arm,
            ev.drum,
            False,  # auto: drumc.sticking chooses arms later
            ev.ring,
        )

    def rest(self, item: _Item, ev: RRest) -> PlacedRest:
        angle = self.score.home if ev.angle is None else ev.angle
        beats = float(self.tm.beats(item.start))
        return PlacedRest(item.start, item.duration, angle, beats, ev.span, ev.arm)


def _anchor(ev: RNote, on_impact: bool) -> Anchor:
    """The note's anchor, ``auto`` resolved by its clock and direction (see the module doc)."""
    if ev.anchor != "auto":
        return ev.anchor
    return "impact" if on_impact else "start"


# Resolved event → how it is laid out: layout(placer, event, start, metric) -> items,
# each layout taking its own event type.
LAYOUTS: dict[type, Callable[..., list[_Item]]] = {
    RNote: _Placer.note_items,
    RRest: _Placer.rest_items,
    RPlay: _Placer.play,
    RRepeat: _Placer.repeat,
}
