"""Realize: simulate each distinct stroke once, then apply each note's transforms.

A note's phrase is ``reverse(change_range(stretch(simulate(spec))))`` with the
transforms it asks for.  Simulation goes through ``drumc.library.simulate``
(disk-cached); within one compile every distinct spec is simulated once and
every distinct (spec, stretch, range, reverse) is transformed once, so a
score of 100 000 notes over 17 strokes does 17 simulations.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

from . import library, memo, transforms
from .errors import DrumcError, SourceError, raise_collected
from .physics.spec import StrokeResult, StrokeSpec
from .program import PlacedNote, Program

# A range's lo may miss the drumhead angle by this much (rad) and is then
# snapped onto it: composers write -0.262 for θ_max = -0.2623.
HEAD_TOLERANCE = 1e-3

Simulator = Callable[[StrokeSpec], StrokeResult]


@dataclass(frozen=True, slots=True)
class Phrase:
    """One note realized: ``result`` is the transformed stroke it plays."""

    note: PlacedNote
    result: StrokeResult

    @property
    def length(self) -> int:
        return len(self.result.angles)


def default_simulator() -> Simulator:
    """The engine's cached simulator (``drumc.library.simulate``)."""
    return library.simulate


def realize(program: Program, simulate: Simulator | None = None) -> tuple[Phrase, ...]:
    """Realize every note of ``program``, in note order.

    All notes' errors (bad stretch, bad range, failed simulation) are
    collected and raised together, each at its note's span.
    """
    rate = program.controller.rate
    simulated: dict[StrokeSpec, StrokeResult] = {}
    if simulate is None:  # the cached engine: what the cache lacks is simulated on every core
        distinct = {id(note.spec): note.spec for note in program.notes}.values()
        wanted = [at_rate(spec, rate) for spec in distinct]
        session = memo.ACTIVE
        # A watch session keeps its strokes (``_kept``): only new ones are read from disk.
        new = [s for s in wanted if session is None or not session.holds(("stroke", s))]
        simulated = library.simulate_missing(new)
        if session is not None:
            for spec, result in simulated.items():
                session.put(("stroke", spec), result)
    simulate = simulate or default_simulator()
    transformed: dict[tuple, StrokeResult] = {}
    # Hashing a spec walks its profiles; notes of one stroke share the spec
    # object, so look it up by identity first (the spec is kept alive here).
    by_id: dict[tuple, tuple[StrokeSpec, StrokeResult]] = {}
    phrases, errors = [], []
    for note in program.notes:
        fast = (id(note.spec), note.stretch, note.range, note.reverse)
        try:
            if fast not in by_id:
                spec = at_rate(note.spec, rate)
                by_id[fast] = (note.spec, _variant(note, spec, simulate, simulated, transformed))
            phrases.append(Phrase(note, by_id[fast][1]))
        except DrumcError as error:
            errors.append(_at_note(error, note))
    raise_collected(errors)
    return tuple(phrases)


def at_rate(spec: StrokeSpec, rate: int) -> StrokeSpec:
    """``spec`` sampled at ``rate`` Hz for the same duration (the engine is continuous).

    A stroke's ``length`` is counted at its own rate; the stream plays at the
    controller's, so the physics is sampled there rather than its samples
    replayed at another speed.
    """
    if spec.rate == rate:
        return spec
    length = max(2, round(spec.length_samples * rate / spec.rate))
    return dataclasses.replace(spec, rate=rate, length_samples=length)


def _variant(
    note: PlacedNote, spec: StrokeSpec, simulate: Simulator, simulated: dict, transformed: dict
):
    """The transformed stroke of ``note`` (its ``spec`` at the stream's rate), each made once."""
    key = (spec, note.stretch, note.range, note.reverse)
    if key not in transformed:
        if spec not in simulated:
            simulated[spec] = _kept(("stroke", spec), lambda: simulate(spec))
        transformed[key] = _kept(("variant", key), lambda: transform(note, simulated[spec]))
    return transformed[key]


def _kept(key: tuple, make: Callable[[], StrokeResult]) -> StrokeResult:
    """``make()``, or in a watch session the result an earlier build made for ``key``."""
    return make() if memo.ACTIVE is None else memo.ACTIVE.get(key, make)


def transform(note: PlacedNote, result: StrokeResult) -> StrokeResult:
    """Apply ``note``'s stretch, range and reverse (in that order) to ``result``."""
    if note.stretch != 1.0:
        result = transforms.stretch(result, note.stretch)
    if note.range is not None:
        lo, hi = note.range
        result = transforms.change_range(result, _head_lo(note, result, lo), hi)
    if note.reverse:
        result = transforms.reverse(result)
    return result


def _head_lo(note: PlacedNote, result: StrokeResult, lo: float) -> float:
    """A striking stroke's range must start at the drumhead (thesis 5.2.1)."""
    if len(result.impact_times) == 0 or not math.isfinite(result.floor):
        return lo
    if abs(lo - result.floor) > HEAD_TOLERANCE:
        raise SourceError(
            f"range lo of '{note.stroke}' must be the drumhead angle {result.floor:.4f} rad: "
            f"the stroke hits the head, and with lo = {lo:.4f} rad its hits would land "
            f"{'in the air' if lo > result.floor else 'below the head'}",
            note.span,
            hint="only strokes that never touch the head (e.g. a preparation) take another lo",
        )
    return result.floor


def _at_note(error: DrumcError, note: PlacedNote) -> DrumcError:
    if error.span is not None or note.span is None:
        return error
    located = SourceError(f"note '{note.stroke}': {error.message}", note.span, error.hint)
    located.__cause__ = error
    return located
