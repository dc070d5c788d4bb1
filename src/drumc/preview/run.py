"""The preview's front door: a compiled score and a plant → the tracked run and its report.

``preview(compilation, plant)`` chains the pieces: the arm (the plant holding
the orchestra's stick over its drum), the reference at the loop rate, the
feedforward and gain schedule if asked for, the loop, and the figures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..compiler import Compilation
from ..ensemble import ArmCompilation
from ..errors import ParameterError
from ..physics.spec import BounceStroke
from ..physics.stick import MINIBALL, SNARE, Stick
from ..stream import MotorStream
from .feedforward import reference_torque
from .lead import lead_reference
from .linear import is_stable, largest_pole, require_stable
from .loop import Arm, HeadChange, Trace, arm_for, resting_state, simulate
from .plant import Plant
from .report import NoteFigures, note_figures, summary
from .schedule import GainTable, gain_changes, gain_schedule


@dataclass(frozen=True, eq=False)
class Preview:
    """One preview run.

    reference: (N,) rad at the loop rate, what the loop was given (shifted
    earlier per note with lead compensation); written: (N,) the stream as
    written, at the loop rate, which every figure compares against;
    feedforward: (N,) N·m or None; schedule: (n, 3) kp, ki, kd per stream tick.
    """

    stream: MotorStream
    plant: Plant
    arm: Arm
    reference: np.ndarray
    written: np.ndarray
    feedforward: np.ndarray | None
    schedule: np.ndarray
    trace: Trace
    notes: list[NoteFigures]
    summary: dict
    lead_ms: dict[int, float]

    def as_dict(self) -> dict:
        """The ``--json`` structure: ``{"notes": [...], "summary": {...}}``."""
        return {"notes": [n.as_dict() for n in self.notes], "summary": self.summary}


def stick_of(compilation: Compilation | ArmCompilation) -> tuple[Stick, float]:
    """The stick and the head's restitution of the first bouncing stroke (default: Table 1)."""
    for note in compilation.program.notes:
        if isinstance(note.spec, BounceStroke):
            return note.spec.stick, note.spec.drum.restitution
    return MINIBALL, SNARE.restitution


def loop_repeat(plant: Plant, stream: MotorStream) -> int:
    """Loop ticks per stream sample; the loop rate must be a whole multiple of the stream's."""
    ratio = plant.rate / stream.rate
    if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
        raise ParameterError(
            f"[loop] rate_hz must be a whole multiple of the stream's {stream.rate} Hz "
            f"(the host feeds one sample per {1000 / stream.rate:g} ms), got {plant.rate:g} Hz"
        )
    return round(ratio)


def check_gains(plant: Plant, arm: Arm, table: GainTable | None, origin: str) -> None:
    """Raise if the plant file's gains, or any entry of the gain table, is unstable."""
    require_stable(plant, arm, plant.kp, plant.ki, plant.kd, f"{origin} [pid]")
    if table is None:
        return
    at = table.section
    entries = {f"[{at}default]": table.default}
    entries |= {f"[{at}stroke.{k}]": g for k, g in table.strokes.items()}
    for where, gains in entries.items():
        require_stable(plant, arm, *gains.as_tuple(), f"{table.source} {where}")


def preview(
    compilation: Compilation | ArmCompilation,
    plant: Plant,
    table: GainTable | None = None,
    lead: bool = False,
    arm: Arm | None = None,
) -> Preview:
    """Simulate the loop tracking the compiled stream; with ``lead``, a second run
    whose notes are each shifted earlier by the lag the first run measured."""
    stream = compilation.stream
    if arm is None:
        stick, restitution = stick_of(compilation)
        arm = arm_for(plant, stick, stream.head, restitution)
    table = table or GainTable.of_plant(plant)
    first = _run(compilation, plant, arm, table, stream.angles, {})
    if not lead or first.trace.unstable:
        return first
    shifts = {n.note: n.lag_ms for n in first.notes if n.lag_ms is not None}
    shifted = lead_reference(stream, {k: v / 1000.0 for k, v in shifts.items()})
    return _run(compilation, plant, arm, table, shifted, shifts)


def _run(compilation, plant, arm, table, angles, lead_ms) -> Preview:
    stream = compilation.stream
    repeat = loop_repeat(plant, stream)
    reference = np.repeat(np.asarray(angles, dtype=float), repeat)
    written = np.repeat(stream.angles, repeat)
    impacts = np.array([o.time for o in stream.onsets], dtype=float)
    if lead_ms:
        impacts = np.array([o.time - lead_ms.get(o.note, 0.0) / 1000 for o in stream.onsets])
    ff = None
    if plant.feedforward:
        ff = np.repeat(reference_torque(angles, stream.rate, plant, arm, impacts), repeat)
    schedule = gain_schedule(stream, table)
    start = resting_state(float(reference[0]), plant, arm, table.default.ki, ff is not None)
    heads = head_schedule(compilation, repeat) if isinstance(compilation, ArmCompilation) else None
    trace = simulate(reference, plant, arm, ff, gain_changes(schedule, repeat), start, heads=heads)
    notes, struck = note_figures(stream, compilation.program, trace, written)
    info = _info(plant, arm, table, schedule, lead_ms)
    figures = summary(stream, notes, struck, trace, written, info)
    return Preview(stream, plant, arm, reference, written, ff, schedule, trace, notes,
                   figures, lead_ms)  # fmt: skip


def head_schedule(compilation: ArmCompilation, repeat: int) -> list[HeadChange]:
    """A kit arm's heads: from the tick each note begins, the head of the drum it strikes
    (the note's own floor) and that drum's restitution; the first from tick 0."""
    stream = compilation.stream
    begins = {m.note: m.time for m in stream.markers if m.kind == "note" and m.note is not None}
    changes = []
    for p in compilation.phrases:
        spec = p.note.spec
        c = spec.drum.restitution if isinstance(spec, BounceStroke) else SNARE.restitution
        tick = round(begins.get(p.note.index, p.note.start) * stream.rate) * repeat
        changes.append(HeadChange(tick, float(p.result.floor), c))
    changes.sort(key=lambda h: h.tick)
    if changes:
        changes[0] = HeadChange(0, changes[0].head, changes[0].restitution)
    return changes


def _info(plant: Plant, arm: Arm, table: GainTable, schedule: np.ndarray, lead_ms) -> dict:
    rows = np.unique(schedule, axis=0) if len(schedule) else np.zeros((0, 3))
    poles = [largest_pole(plant, arm, *map(float, g)) for g in rows]
    return {
        "plant": plant.name,
        "rate_hz": plant.rate,
        "feedforward": plant.feedforward,
        "gains": table.source or "plant",
        "kp": table.default.kp,
        "ki": table.default.ki,
        "kd": table.default.kd,
        "strokes_with_own_gains": len(table.strokes),
        "torque_limit_nm": plant.stick_torque_limit,
        "linear_pole_max": max(poles, default=None),
        "linear_stable": all(is_stable(plant, arm, *map(float, g)) for g in rows),
        "lead": bool(lead_ms),
    }
