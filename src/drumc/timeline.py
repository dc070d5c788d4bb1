"""The sorted score: every note and rest with its place in beats and seconds.

Like Csound's sorted score listing, this shows where the placement stage put
each event after tempo, meter, ``+`` starts, motifs and repeats were applied,
so a composer can check the arithmetic of a score without listening to it.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TypeGuard

from .program import PlacedNote, PlacedRest, Program
from .stream import Onset

HEADER = (
    f"{'#':>5}  {'line':>5}  {'event':<16} {'bar:beat':>10} {'beats':>9} "
    f"{'start s':>10} {'dur s':>8} {'1st hit s':>10}  transforms"
)


def _metric(beats: float | None) -> TypeGuard[float]:
    # Events before bar 1 (an ``origin`` passage) are in free time: no bar to show.
    return beats is not None and beats >= 0


def bar_beat(program: Program, beats: float | None) -> str:
    """``bar:beat`` of a metric position, or ``free`` before bar 1."""
    if not _metric(beats) or program.tempo_map is None:
        return "free"
    bar, beat = program.tempo_map.beats_to_bar_beat(beats)
    return f"{bar}:{beat:g}"


def _transforms(note: PlacedNote) -> str:
    parts = []
    if note.arm is not None:
        # A kit's note: who plays it and on what; "(auto)" when drumc chose the arm.
        parts.append(f"arm={note.arm}{' (auto)' if note.auto else ''} on={note.drum}")
    if note.stretch != 1.0:
        parts.append(f"stretch={note.stretch:g}")
    if note.range is not None:
        parts.append(f"range={note.range[0]:g}..{note.range[1]:g}")
    if note.reverse:
        parts.append("reverse")
    if note.anchor != "start":
        parts.append(f"anchor={note.anchor}")
    return " ".join(parts)


def _row(program: Program, event: PlacedNote | PlacedRest, first_hits: dict[int, float]) -> str:
    line = str(event.span.line) if event.span is not None else "-"
    beats = f"{event.beats:9.3f}" if _metric(event.beats) else f"{'-':>9}"
    hit = None
    if isinstance(event, PlacedNote):
        index, label, extra = str(event.index), event.stroke, _transforms(event)
        hit = first_hits.get(event.index)
    else:
        index, label, extra = "r", f"rest {event.angle:g} rad", ""
    hit_text = f"{hit:10.4f}" if hit is not None else f"{'-':>10}"
    return (
        f"{index:>5}  {line:>5}  {label:<16} {bar_beat(program, event.beats):>10} {beats} "
        f"{event.start:10.4f} {event.duration:8.4f} {hit_text}  {extra}"
    ).rstrip()


def format_timeline(program: Program, onsets: Iterable[Onset] = ()) -> str:
    """One line per note and rest, in time order, under a header.

    A note's position is where its stroke begins (or, for ``anchor=impact``,
    where it first strikes); given the compiled
    ``onsets``, the listing also shows when each note first strikes the head
    (the drop takes from a few tens of ms to a few hundred).
    """
    first_hits: dict[int, float] = {}
    for onset in onsets:
        first_hits.setdefault(onset.note, onset.time)
    events: list[PlacedNote | PlacedRest] = sorted(
        [*program.notes, *program.rests],
        key=lambda e: (e.start, isinstance(e, PlacedRest)),
    )
    return "\n".join([HEADER, *(_row(program, e, first_hits) for e in events)])
