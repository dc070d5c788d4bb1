"""Sticking: give every note of a kit score its arm and drum, then split the score by arm.

A note that names its arm (``R``, ``arm=R``) keeps it; its drum is ``on=``
or the arm's first drum.  A note that names no arm strikes ``on=`` or the
kit's default drum (the first arm's first drum) and is played by

- ``sticking written`` (the default): the first arm, in declaration order,
  that reaches that drum;
- ``sticking auto``: of the arms that reach the drum, one that is free at
  the note's stroke begins (its previous stroke has ended), the one idle
  longest if several are: a run of notes alternates hands, and a note falls
  to the other hand while one is still busy.  If no arm is free, the one that
  frees soonest (the assembly then reports the overlap at the note's line).
  An impact-anchored note begins before its position by its first impact
  time on that arm and drum (simulated, through the same cache as realize).

``split`` then makes one single-arm :class:`~drumc.program.Program` per arm:
its notes (keeping their score-wide index) with each stroke re-specified for
the arm's stick and the drum's height under it (``drumc.kit.for_arm``), its
rests (a rest naming no arm holds every arm), its controller, and as floor
the lowest head among its drums.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

from .kit import Kit, for_arm
from .physics.spec import StrokeResult, StrokeSpec
from .program import PlacedNote, Program

FREE_TOLERANCE_S = 1e-9  # a stroke ending this close to the next start has ended


Simulator = Callable[[StrokeSpec], StrokeResult]


def assign(program: Program, simulate: Simulator) -> Program:
    """``program`` with the arm and drum of every note decided (see the module doc)."""
    kit = program.kit
    assert kit is not None  # only a kit's program is stuck
    span = _Span(kit, simulate)
    default_drum = next(iter(kit.arms.values())).drums[0]
    busy = dict.fromkeys(kit.arms, -math.inf)  # when each arm's last stroke ends, s
    used = dict.fromkeys(kit.arms, -math.inf)  # when each arm's last stroke began, s
    # Only sticking auto asks which arm is free; the spans (a simulation per stroke, arm
    # and drum) are worked out only when a note is left to it.
    timed = program.sticking == "auto" and any(n.arm is None for n in program.notes)
    notes = []
    for note in sorted(program.notes, key=lambda n: (n.start, n.index)):
        if note.arm is not None:
            # A note stuck before (drumc.solve sticks a kit to solve it) keeps its verdict.
            arm, drum, auto = note.arm, note.drum or kit.arms[note.arm].drums[0], note.auto
        else:
            drum = note.drum or default_drum
            arm, auto = _choose(kit, drum, note, program.sticking, busy, used, span)
        if timed:
            begin, end = span(note, arm, drum)
            busy[arm] = max(busy[arm], end)
            used[arm] = begin
        notes.append(replace(note, arm=arm, drum=drum, auto=auto))
    notes.sort(key=lambda n: n.index)
    return replace(program, notes=tuple(notes))


class _Span:
    """(begin, end) s of a note's stroke on an arm and drum: its position, moved earlier
    by the first impact time for an impact-anchored note."""

    def __init__(self, kit: Kit, simulate: Simulator):
        self.kit, self.simulate = kit, simulate
        self.leads: dict[tuple, float] = {}

    def __call__(self, note: PlacedNote, arm: str, drum: str) -> tuple[float, float]:
        lead = self._lead(note, arm, drum) if note.anchor == "impact" else 0.0
        return note.start - lead, note.start - lead + note.duration

    def _lead(self, note: PlacedNote, arm: str, drum: str) -> float:
        key = (id(note.spec), arm, drum, note.reverse)
        if key not in self.leads:
            result = self.simulate(for_arm(note.spec, self.kit, arm, drum))
            times, length = result.impact_times, len(result.angles) / result.rate
            first = 0.0
            if len(times):
                first = length - float(times[-1]) if note.reverse else float(times[0])
            self.leads[key] = first
        return self.leads[key] * note.stretch


def _choose(kit: Kit, drum: str, note: PlacedNote, sticking, busy, used, span) -> tuple[str, bool]:
    candidates = kit.reaching(drum)
    if sticking != "auto":
        return candidates[0], False
    free = [a for a in candidates if busy[a] <= span(note, a, drum)[0] + FREE_TOLERANCE_S]
    if free:
        return min(free, key=lambda a: used[a]), True  # min keeps declaration order on ties
    return min(candidates, key=lambda a: busy[a]), True


def split(program: Program) -> dict[str, Program]:
    """One single-arm program per arm of the kit, in declaration order (see the module doc)."""
    kit = program.kit
    assert kit is not None
    out = {}
    for name, arm in kit.arms.items():
        # One spec object per (stroke, drum): later stages key their work by identity.
        specs: dict[tuple[int, str], StrokeSpec] = {}
        notes = []
        for n in program.notes:
            if n.arm == name:
                drum = n.drum or arm.drums[0]
                key = (id(n.spec), drum)
                if key not in specs:
                    specs[key] = for_arm(n.spec, kit, name, drum)
                notes.append(replace(n, spec=specs[key]))
        rests = tuple(r for r in program.rests if r.arm in (None, name))
        out[name] = replace(
            program,
            notes=tuple(notes),
            rests=rests,
            controller=arm.controller,
            head=min(kit.head(name, d) for d in arm.drums),
            arm=name,
        )
    return out
