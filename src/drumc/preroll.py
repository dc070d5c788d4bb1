"""Pre-roll: room before bar 1 for the first drops of a metric score.

In bars and beats a note lands where it is written (its first impact is its
position), so a note on 1:1 of a score whose bar 1 starts at 0 s would have to
begin its drop before the stream does.  A composer writes music from 1:1, as
in any DAW: when a metric score has no ``origin`` line, bar 1 moves later by
the room its earliest strokes need, rounded up to ``PRE_ROLL_STEP_S``, and the
whole piece (every note, rest and the tempo map) moves with it.  The stream
then starts with the stick waiting at home.  An ``origin`` line places bar 1
where it says, and a stroke that cannot begin in time there stays an error.
"""

from __future__ import annotations

import dataclasses
import math

from .items import EARLY_TOLERANCE_S, stroke_begin
from .program import Program
from .realize import Phrase
from .timing import TempoMap

PRE_ROLL_STEP_S = 0.05  # bar 1 moves in whole steps of this: round numbers in the files


def pre_roll(program: Program, phrases: tuple[Phrase, ...]) -> tuple[Program, tuple[Phrase, ...]]:
    """``program`` and ``phrases`` moved later by the pre-roll they need (none: as given)."""
    return moved_later(program, phrases, pre_roll_seconds(program, phrases))


def moved_later(
    program: Program, phrases: tuple[Phrase, ...], shift: float
) -> tuple[Program, tuple[Phrase, ...]]:
    """Every note, rest and the tempo map of ``program`` ``shift`` s later."""
    if not shift:
        return program, phrases
    notes = {p.note.index: dataclasses.replace(p.note, start=p.note.start + shift) for p in phrases}
    moved = dataclasses.replace(
        program,
        notes=tuple(notes.get(n.index, n) for n in program.notes),
        rests=tuple(dataclasses.replace(r, start=r.start + shift) for r in program.rests),
        tempo_map=_later(program.tempo_map, shift),
    )
    return moved, tuple(Phrase(notes[p.note.index], p.result) for p in phrases)


def pre_roll_seconds(program: Program, phrases: tuple[Phrase, ...]) -> float:
    """How much later bar 1 must start so no stroke begins before 0 s (0 if none, or if
    the score places bar 1 itself)."""
    if not program.pre_roll:
        return 0.0
    early = max((-stroke_begin(p) for p in phrases), default=0.0)
    if early <= EARLY_TOLERANCE_S:
        return 0.0
    steps = math.ceil(early / PRE_ROLL_STEP_S - 1e-9)
    return round(steps * PRE_ROLL_STEP_S, 9)  # 0.15, not 0.15000000000000002


def _later(tempo_map: TempoMap | None, shift: float) -> TempoMap | None:
    if tempo_map is None:
        return None
    meters = [m for m, _ in tempo_map.meters]
    return TempoMap(tempo_map.points, meters, tempo_map.origin + shift)
