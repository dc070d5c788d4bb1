"""Slice: ``--from`` / ``--to`` compile a passage of a score instead of all of it.

A position is ``BAR:BEAT`` (bars from 1, beats from 1 in the bar's meter,
fractions allowed: ``5:2.5``) or seconds for free time (``12.5s``, or a bare
``12.5``).  The passage between ``--from`` A and ``--to`` B is:

- every note whose position (the time the score gives it: where its stroke
  begins, or where it lands when anchored at its impact) lies in [A, B); each
  plays whole, so the last may ring past B: a stroke is never cut in mid-air;
- every rest that overlaps [A, B), cut to begin no earlier than the lead-in.

The sliced stream starts ``LEAD_IN_S`` before A with the stick at rest at the
score's ``home``, exactly as a score starts: the first note is prepared from
there by the ordinary preparation (so sample ``round(LEAD_IN_S · rate)`` of
the slice is position A; an impact-anchored note whose stroke begins before A
gets a longer lead-in).  The passage is then assembled and verified like any
score, so a slice that is written or played has passed the safety verdict on
its own.  Without ``--from`` the slice starts where the score does (no
lead-in); without ``--to`` it runs to the score's end.

A kit score is stuck whole first (every note keeps the arm and drum of the
whole build), then each arm's passage is compiled on its own as
``drumc.ensemble`` compiles a kit, all arms moved by one shift (the longest
lead-in any arm needs): sample 0 is the same instant on every arm.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from dataclasses import dataclass

from .assemble import PREP_PREFERRED_S, assemble
from .compiler import Compilation, compile_loaded
from .ensemble import KitCompilation, assemble_kit
from .errors import ParameterError
from .frontend import load_program
from .items import stroke_begin
from .limits import MAX_DURATION_S, check_number
from .preroll import pre_roll_seconds
from .program import PlacedNote, PlacedRest, Program
from .realize import Phrase, default_simulator, realize
from .safety import verify
from .sticking import assign, split
from .tails import rest_to_rest_seconds
from .timing import TempoMap

LEAD_IN_S = PREP_PREFERRED_S  # s before --from: one unhurried preparation from home
MAX_BAR = 1_000_000  # bars: far beyond any score (4 h at 1000 bpm in 1/64 is ~240k bars)
_BAR_BEAT = re.compile(r"^\s*(\d+)\s*:\s*(\d+(?:\.\d*)?)\s*$")
_SECONDS = re.compile(r"^\s*(\d+(?:\.\d*)?|\.\d+)\s*(s)?\s*$")


@dataclass(frozen=True, slots=True)
class Position:
    """A ``--from``/``--to`` value as given: a bar and beat, or seconds."""

    text: str
    bar: int | None = None
    beat: float | None = None
    seconds: float | None = None

    def time(self, tempo_map: TempoMap | None) -> float:
        """Clock time of the position in the score, s."""
        if self.seconds is not None:
            return self.seconds
        if tempo_map is None:
            raise ParameterError(f"position {self.text!r} is in bars, but the score has no bars")
        assert self.bar is not None and self.beat is not None
        try:
            beats = tempo_map.bar_beat_to_beats(self.bar, self.beat)
        except ParameterError as error:
            raise ParameterError(f"position {self.text!r}: {error.message}") from None
        return float(tempo_map.seconds(beats))


def parse_position(text: str) -> Position:
    """``BAR:BEAT`` or seconds (``12.5s``, ``12.5``), through the validation layer."""
    if m := _BAR_BEAT.match(text):
        bar = check_number(int(m[1]), f"the bar of {text!r}", 1, MAX_BAR)
        beat = check_number(float(m[2]), f"the beat of {text!r}", 1, 1e6)
        return Position(text, bar=int(bar), beat=beat)
    if m := _SECONDS.match(text):
        seconds = check_number(float(m[1]), f"the time {text!r}", 0, MAX_DURATION_S, "s")
        return Position(text, seconds=seconds)
    raise ParameterError(
        f"cannot read the position {text[:40]!r}",
        hint="write BAR:BEAT (5:1, 5:2.5) or seconds (12.5s)",
    )


@dataclass(frozen=True, slots=True)
class Window:
    """The passage [start, stop) of a score, s (None: from its start / to its end)."""

    start: float | None
    stop: float | None
    label: str

    def holds(self, t: float) -> bool:
        return (self.start is None or t >= self.start) and (self.stop is None or t < self.stop)


def window(program: Program, start: Position | None, stop: Position | None) -> Window:
    """The clock times of ``--from``/``--to`` in ``program``; start must be before stop."""
    t0 = start.time(program.tempo_map) if start else None
    t1 = stop.time(program.tempo_map) if stop else None
    label = f"{start.text if start else 'the start'} to {stop.text if stop else 'the end'}"
    if t0 is not None and t1 is not None and not t0 < t1:
        raise ParameterError(f"--from must come before --to: {label} is {t0:.3f} s to {t1:.3f} s")
    return Window(t0, t1, label)


def compile_slice(
    path: str | os.PathLike, start: Position | None = None, stop: Position | None = None
) -> Compilation | KitCompilation:
    """The score at ``path`` compiled whole (no positions) or its passage (see module doc)."""
    program = load_program(path)
    if start is None and stop is None:
        return compile_loaded(program)
    return slice_program(program, window(program, start, stop))


def slice_program(program: Program, win: Window) -> Compilation | KitCompilation:
    """realize → shift → assemble → verify of the notes and rests ``win`` holds."""
    if program.kit is not None:
        return slice_kit(program, win)
    notes, rests = _held(program, win)
    phrases = realize(dataclasses.replace(program, notes=notes, rests=()))
    shift = _shift(program, phrases, win)
    moved, placed = _moved(program, phrases, rests, shift)
    assembly = assemble(moved, placed)
    return Compilation(placed, moved, assembly, verify(assembly))


def slice_kit(program: Program, win: Window) -> KitCompilation:
    """A kit's passage: the whole score stuck first (so every note keeps the arm the whole
    build gives it), then every arm's notes and rests in ``win`` realized, moved by one
    shift (the earliest any arm needs: the arms share the clock) and compiled per arm."""
    stuck = assign(program, default_simulator())
    notes, rests = _held(stuck, win)
    programs = split(dataclasses.replace(stuck, notes=notes, rests=rests))
    realized = {name: realize(dataclasses.replace(p, rests=())) for name, p in programs.items()}
    shift = min(_shift(programs[name], phrases, win) for name, phrases in realized.items())
    for name, phrases in realized.items():
        realized[name], programs[name] = _moved(
            programs[name], phrases, programs[name].rests, shift
        )
    _, placed = _moved(stuck, (), rests, shift)
    placed = dataclasses.replace(
        placed, notes=tuple(dataclasses.replace(n, start=n.start - shift) for n in notes)
    )
    return assemble_kit(placed, programs, realized)


def _held(program: Program, win: Window) -> tuple[tuple[PlacedNote, ...], tuple[PlacedRest, ...]]:
    """The notes and rests of ``program`` that ``win`` holds (none: a ParameterError)."""
    notes = tuple(n for n in program.notes if win.holds(n.start))
    rests = _rests_in(program.rests, win)
    if not notes and not rests:
        raise ParameterError(f"nothing to play from {win.label}: no note or rest there")
    return notes, rests


def _moved(
    program: Program, phrases: tuple[Phrase, ...], rests: tuple[PlacedRest, ...], shift: float
) -> tuple[tuple[Phrase, ...], Program]:
    """``phrases`` and ``program`` (with them and ``rests``) in slice time: ``shift`` earlier."""
    moved = tuple(
        Phrase(dataclasses.replace(p.note, start=p.note.start - shift), p.result) for p in phrases
    )
    placed = dataclasses.replace(
        program,
        notes=tuple(p.note for p in moved),
        rests=tuple(_moved_rest(r, shift) for r in rests),
        tempo_map=_shifted_map(program.tempo_map, shift),
    )
    return moved, placed


def lead_in(program: Program) -> float:
    """Seconds before ``--from``: enough to prepare any angle from home, at least LEAD_IN_S."""
    c = program.controller
    return max(LEAD_IN_S, rest_to_rest_seconds(c.max_angle - c.min_angle, c))


def _shift(program: Program, phrases: tuple[Phrase, ...], win: Window) -> float:
    """Score time of the slice's sample 0 (a whole number of samples)."""
    if win.start is None:  # the piece's own start: its pre-roll, as a whole build has
        return -pre_roll_seconds(program, phrases)
    rate = program.controller.rate
    early = max((win.start - stroke_begin(p) for p in phrases), default=0.0)
    lead = math.ceil((lead_in(program) + max(early, 0.0)) * rate - 1e-9)
    return (round(win.start * rate) - lead) / rate


def _rests_in(rests: tuple[PlacedRest, ...], win: Window) -> tuple[PlacedRest, ...]:
    return tuple(
        r
        for r in rests
        if (win.stop is None or r.start < win.stop)
        and (win.start is None or r.start + r.duration > win.start)
    )


def _moved_rest(rest: PlacedRest, shift: float) -> PlacedRest:
    """``rest`` in slice time, cut so it begins no earlier than the slice."""
    start = max(rest.start - shift, 0.0)
    end = rest.start + rest.duration - shift
    return dataclasses.replace(rest, start=start, duration=end - start)


def _shifted_map(tempo_map: TempoMap | None, shift: float) -> TempoMap | None:
    """The same bars and tempi with the clock moved by ``shift`` (for MIDI and the timeline)."""
    if tempo_map is None or shift == 0.0:
        return tempo_map
    meters = [m for m, _ in tempo_map.meters]
    return TempoMap(tempo_map.points, meters, tempo_map.origin - shift)
