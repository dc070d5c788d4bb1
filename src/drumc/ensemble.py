"""A kit score compiled arm by arm: stick → split → (realize, assemble, verify) per arm.

Each arm is assembled, prepared and verified on its own with the single-arm
pipeline, against its own controller and heads.  Every arm's stream then
spans the whole piece: a stream that ends early holds its last angle to the
end, an arm that plays nothing holds the home angle, so a host starts every
joint together and they stop together.  Only the impacts are merged, in time
order, each with its arm and drum, for the kit-wide outputs (onsets, MIDI,
audio).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from . import forks
from .assemble import Assembly, Segment, assemble
from .errors import DrumcError, SafetyError, in_source_order, raise_collected
from .limits import ANGLE_ROUNDOFF
from .preroll import moved_later, pre_roll_seconds
from .program import Program
from .realize import Phrase, Simulator, default_simulator, realize
from .safety import Verdict, check
from .sticking import assign, split
from .stream import MotorStream, Onsets, PieceSamples


@dataclass(frozen=True, eq=False)
class ArmCompilation:
    """One arm's compile: its program, phrases, assembly (padded) and verdict."""

    program: Program
    phrases: tuple[Phrase, ...]
    assembly: Assembly
    verdict: Verdict

    @property
    def stream(self) -> MotorStream:
        return self.assembly.stream


@dataclass(frozen=True, eq=False)
class KitCompilation:
    """The whole kit: the stuck program (every note with its arm and drum) and each arm."""

    program: Program
    arms: dict[str, ArmCompilation]
    stream: MotorStream  # kit-wide: every arm's impacts; the first arm's angles

    @property
    def verdicts(self) -> dict[str, Verdict]:
        return {name: arm.verdict for name, arm in self.arms.items()}


def compile_kit(program: Program, simulate: Simulator | None = None) -> KitCompilation:
    """stick → split → realize, assemble, verify per arm; all errors raised together (the
    notes come solved for their arms and drums: ``drumc.solve`` chose the arms first)."""
    program = assign(program, simulate or default_simulator())
    programs = split(program)
    realized = {name: realize(p, simulate) for name, p in programs.items()}
    # Every arm moves by the pre-roll the earliest of them needs: they share bar 1.
    shift = max(pre_roll_seconds(programs[n], ph) for n, ph in realized.items())
    for name, phrases in realized.items():
        programs[name], realized[name] = moved_later(programs[name], phrases, shift)
    return assemble_kit(program, programs, realized, side_by_side=simulate is None)


def assemble_kit(
    program: Program,
    programs: dict[str, Program],
    realized: dict[str, tuple[Phrase, ...]],
    side_by_side: bool = True,
) -> KitCompilation:
    """assemble, pad and verify every arm of placed, realized arm programs (a whole piece,
    or a passage: drumc.slicing); all errors raised together."""
    errors: list[DrumcError] = []
    built = _assembled(programs, realized, errors, side_by_side)
    raise_collected(in_source_order(errors, program.source))
    if all(b is None for b in built.values()):
        assemble((), next(iter(programs.values())))  # raises: nothing to play
    # Every arm lasts as long as the longest (in seconds: arms may run at other rates).
    end = max(b[1].stream.length / b[1].stream.rate for b in built.values() if b is not None)
    arms = {}
    for name, arm_program in programs.items():
        length = math.ceil(end * arm_program.controller.rate - 1e-9)
        phrases, assembly = built[name] or ((), _idle(arm_program, length))
        assembly = _padded(assembly, length)
        arms[name] = ArmCompilation(arm_program, phrases, assembly, _verify(assembly, phrases))
    errors = [e for arm in arms.values() for e in arm.verdict.errors]
    raise_collected(in_source_order(errors, program.source))
    return KitCompilation(program, arms, _merged(program, arms))


# Arms of a piece up to this long (s: 10 minutes, as the outputs) are assembled side
# by side; a longer piece's one after another, one arm's plan in memory at a time.
SIDE_BY_SIDE_MAX_S = 600.0


def _assembled(
    programs: dict[str, Program],
    realized: dict[str, tuple[Phrase, ...]],
    errors: list[DrumcError],
    side_by_side: bool,
) -> dict[str, tuple[tuple[Phrase, ...], Assembly] | None]:
    """Each arm's phrases and assembly (None: it plays nothing); its errors go to
    ``errors``.  The arms are independent: with the cached engine, a short piece's are
    assembled in forked children (``drumc.forks``), each inheriting its phrases and
    sending back only its assembly."""
    end = max(
        (p.note.start + p.length / p.result.rate for ph in realized.values() for p in ph),
        default=0.0,
    )
    jobs = [functools.partial(_assemble_arm, programs[n], realized[n]) for n in programs]
    workers = None if side_by_side and end <= SIDE_BY_SIDE_MAX_S else 1
    built: dict[str, tuple[tuple[Phrase, ...], Assembly] | None] = {}
    for name, (assembly, failed) in zip(programs, forks.run(jobs, workers), strict=True):
        built[name] = None if assembly is None else (realized[name], assembly)
        errors.extend(failed)
    return built


def _assemble_arm(program: Program, phrases: tuple[Phrase, ...]) -> tuple[Assembly | None, list]:
    """(the arm's assembly, or None if it plays nothing or fails; its errors)."""
    if not program.notes and not program.rests:
        return None, []
    try:
        return assemble(phrases, program), []
    except DrumcError as error:
        return None, list(getattr(error, "errors", [error]))


def _idle(program: Program, length: int) -> Assembly:
    """An arm that plays nothing: it holds the home angle for the whole piece (one held
    piece, no thumb force: nothing as long as the piece is held in memory)."""
    held = PieceSamples(
        np.zeros(1, dtype=np.int64), (float(program.rest_angle),), (None,), length, -math.inf, 0.0
    )
    stream = MotorStream(
        name=program.name,
        angles=held,
        onsets=(),
        markers=(),
        controller=program.controller,
        tempo_map=program.tempo_map,
        source=program.source,
        head=program.head,
    )
    return Assembly(stream, (Segment(0, length, "hold", "start", None),), program.head)


def _padded(assembly: Assembly, length: int) -> Assembly:
    """The stream held at its last angle up to ``length`` samples: one more piece in the
    assembler's plan (no whole arrays joined)."""
    stream, n = assembly.stream, assembly.stream.length
    if length <= n:
        return assembly
    last = assembly.segments[-1]
    held = float(stream.samples.angles(n - 1, n)[0])  # as read, lifted onto the head
    samples = stream.samples
    if isinstance(samples, PieceSamples):
        padded = stream.replace(
            angles=PieceSamples(
                np.append(samples.starts, n),
                (*samples.values, held),
                (*samples.grips, None),
                length,
                samples.floor,
                samples.roundoff,
            )
        )
    else:  # a stream built by hand
        grip = stream.grip
        padded = stream.replace(
            angles=np.concatenate([stream.angles, np.full(length - n, held)]),
            grip=None if grip is None else np.concatenate([grip, np.zeros(length - n)]),
        )
    hold = Segment(n, length, "hold", last.label, last.span)
    return Assembly(padded, (*assembly.segments, hold), assembly.floor)


def _verify(assembly: Assembly, phrases: tuple[Phrase, ...]) -> Verdict:
    """The single-arm verdict (floor = the arm's lowest head), plus each note's own
    head: no sample of a note below the head of the drum it strikes."""
    verdict = check(assembly)
    heads = {p.note.index: p.result.floor for p in phrases}
    samples, rate = assembly.stream.samples, assembly.stream.rate
    errors = []
    for seg in assembly.segments:
        head = heads.get(seg.note) if seg.kind == "note" and seg.note is not None else None
        if head is None:
            continue
        piece = samples.angles(seg.start, seg.stop)  # one note's samples, not the stream's
        low = int(np.argmin(piece)) if len(piece) else 0
        if len(piece) and piece[low] < head - ANGLE_ROUNDOFF:
            errors.append(
                SafetyError(
                    f"'{seg.label}' drives the stick to {piece[low]:.4f} rad at "
                    f"{(seg.start + low) / rate:.3f} s, below the head of its drum "
                    f"at {head:.4f} rad",
                    seg.span,
                )
            )
    return dataclasses.replace(verdict, errors=(*verdict.errors, *errors))


def _merged(program: Program, arms: dict[str, ArmCompilation]) -> MotorStream:
    """The kit-wide stream of the onset outputs: every impact in time order (ties in
    arm order), every marker; angles and controller of the first arm."""
    first = next(iter(arms.values())).stream
    markers = sorted((m for arm in arms.values() for m in arm.stream.markers), key=lambda m: m.time)
    return first.replace(
        name=program.name,
        onsets=_joined([a.stream.onsets for a in arms.values()]),
        markers=tuple(markers),
    )


def _joined(parts: list[Onsets]) -> Onsets:
    """The arms' impacts as one set of columns in time order, ties in arm order (a stable
    sort of the joined columns: no Onset object per impact)."""
    offsets = np.cumsum([0] + [len(p.owners) for p in parts])
    owner = np.concatenate([p.owner + offset for p, offset in zip(parts, offsets, strict=False)])
    columns = [
        np.concatenate([getattr(p, name) for p in parts])
        for name in ("times", "speeds", "notes", "rebounds", "restitutions")
    ]
    order = np.argsort(columns[0], kind="stable")
    times, speeds, notes, rebounds, c = (column[order] for column in columns)
    owners = tuple(o for p in parts for o in p.owners)
    return Onsets(times, speeds, notes, rebounds, c, owner[order], owners)
