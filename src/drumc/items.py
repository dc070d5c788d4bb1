"""Notes and rests on the sample grid, in the order the assembler takes them.

Anchors
    A note anchored at its impact (``anchor=impact``, and the default in bars
    and beats) has its position where its anchor impact lands (``anchor_impact``:
    the first, or the stroke's ``main_hit``: a flam lands on its main hit): its
    stroke begins at ``position − t1``, t1 that impact's time in
    the realized phrase (after stretch, range and reverse; a phrase without
    impacts begins at its position).  So the hit lands within half a sample of
    the written time.  A stroke that would begin before t = 0 is an error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import DrumcError, SourceError, Span
from .program import PlacedRest, Program
from .realize import Phrase

EARLY_TOLERANCE_S = 1e-9  # an anchored begin this close to 0 is float round-off, not early


@dataclass(slots=True)
class Item:
    """A note or rest on the sample grid: samples [start, stop), its written position."""

    start: int
    stop: int
    position: float  # s: where the score put it (a note's anchor impact, or its start)
    exact_start: float
    label: str
    span: Span | None
    phrase: Phrase | None = None
    rest: PlacedRest | None = None
    keep: int = 0  # samples of a note that no cut may take (up to its anchor impact)

    @property
    def angles(self) -> np.ndarray:
        if self.phrase is not None:
            return self.phrase.result.angles
        assert self.rest is not None
        return np.full(3, self.rest.angle)

    @property
    def first(self) -> float:
        return float(self.angles[0])

    @property
    def ring(self) -> bool:
        return self.phrase is not None and self.phrase.note.ring


def anchor_impact(phrase: Phrase) -> int | None:
    """Index of the impact a note is anchored on, None without impacts: its stroke's
    ``main_hit`` (default 1, the first), counted as played (reversed too); the last
    impact if the phrase has fewer."""
    impacts = len(phrase.result.impact_times)
    if not impacts:
        return None
    return min(getattr(phrase.note.spec, "main_hit", 1), impacts) - 1


def stroke_begin(phrase: Phrase) -> float:
    """Where ``phrase``'s stroke begins, s: its position, less t1 when impact-anchored."""
    note, result = phrase.note, phrase.result
    k = anchor_impact(phrase)
    if note.anchor == "impact" and k is not None:
        return note.start - float(result.impact_times[k])
    return note.start


def items_of(phrases, program: Program, errors: list[DrumcError]) -> list[Item]:
    """Notes and rests on the sample grid, in the order of their written positions;
    a stroke beginning before t = 0 goes to ``errors``."""
    rate = program.controller.rate
    items = []
    # (t1 or None, keep, length) per distinct phrase and stroke: thousands of notes share one.
    facts: dict[tuple[int, int], tuple[float | None, int, int]] = {}
    for ph in phrases:
        note, result = ph.note, ph.result
        if result.rate != rate:
            raise DrumcError(
                f"'{note.stroke}' was realized at {result.rate} Hz for a "
                f"{rate} Hz stream (realize samples every stroke at the controller rate)"
            )
        key = (id(result), id(note.spec))  # both kept alive by ``phrases``
        if key not in facts:
            k = anchor_impact(ph)
            t1 = None if k is None else float(result.impact_times[k])
            facts[key] = (t1, 1 if t1 is None else math.ceil(t1 * rate), len(result.angles))
        t1, keep, length = facts[key]
        # stroke_begin(ph), with t1 looked up once per phrase
        begin = note.start - t1 if note.anchor == "impact" and t1 is not None else note.start
        if begin < -EARLY_TOLERANCE_S:
            errors.append(_early_error(ph, begin, program))
            continue
        start = max(0, int(round(begin * rate)))
        items.append(
            Item(start, start + length, note.start, begin, note.stroke, note.span, ph, keep=keep)
        )
    for rest in program.rests:
        start, stop = int(round(rest.start * rate)), int(round((rest.start + rest.duration) * rate))
        items.append(Item(start, stop, rest.start, rest.start, "rest", rest.span, rest=rest))
    items.sort(key=lambda it: (it.position, it.rest is not None, it.start))
    return items


def _early_error(phrase: Phrase, begin: float, program: Program) -> SourceError:
    note = phrase.note
    return SourceError(
        f"'{note.stroke}' at {program.time_text(note.start)} hits {note.start - begin:.4f} s "
        f"after its drop begins, so its drop would start {-begin:.4f} s before the score",
        note.span,
        hint=f"start bar 1 later (origin {math.ceil(-begin * 10) / 10:g}s or more), place it at "
        f"{program.time_text(note.start - begin)} or later, or give it anchor=start",
    )
