"""Per-stroke PID gains (thesis 7.1): search kp, ki, kd for each stroke of a score.

For each stroke name, the notes that play it are cut out of a full run with
the starting gains (each window starts in the loop state that run had there,
and spans the note's preparation, the stroke and up to ``TAIL`` s after its
last impact).  scipy's bounded Nelder-Mead then searches log10(kp, ki, kd)
within ``BOUNDS`` of the starting gains for the smallest

    mean over the notes of (first-impact lag / LAG_SCALE)², a miss counting
    as MISS_COST, + (tracking error RMS / ERROR_SCALE)²

subject to the torque limit: the loop saturates as it would on the arm, and
a gain set that keeps the motor saturated longer than the starting gains did
(beyond ``SATURATION_SLACK``) is penalised, as is one whose linearised loop
is unstable.  A stroke keeps its starting gains unless the search improves
on them.  The before and after figures are full runs of the whole score.

A kit arm (an ``ArmCompilation``) is tuned on its own stream as ``drumc preview``
runs it: each window meets the heads of the drums its notes strike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from ..compiler import Compilation
from ..ensemble import ArmCompilation
from .feedforward import reference_torque
from .linear import largest_pole
from .loop import Arm, GainChange, HeadChange, LoopState, resting_state, simulate
from .plant import Plant
from .report import EARLY, LATE, _match
from .run import Preview, head_schedule, loop_repeat, preview
from .schedule import Gains, GainTable, owners

LAG_SCALE = 1.0e-3  # s: one millisecond of first-impact lag costs 1
ERROR_SCALE = 0.01  # rad: 10 mrad of tracking-error RMS costs 1
# A missed first impact costs as much as the latest impact that still counts as a hit.
MISS_COST = (max(EARLY, LATE) / LAG_SCALE) ** 2
SATURATION_SLACK = 0.002  # s per note of saturation beyond the starting gains' allowed free
SATURATION_COST = 1000.0  # per second of saturation beyond the slack, per note
UNSTABLE_COST = 1.0e6
TAIL = 0.3  # s of a note simulated after its last commanded impact
BOUNDS = {"kp": (1 / 4, 8.0), "ki": (1 / 20, 20.0), "kd": (1 / 4, 8.0)}  # × the start
SIMPLEX_STEP = 0.3  # decades: the first steps of the search
MAX_EVALUATIONS = 60  # per stroke


@dataclass(frozen=True, slots=True)
class Window:
    """One note's stretch of the loop: ticks [start, stop), its state at start."""

    note: int
    start: int
    stop: int
    state: LoopState
    onsets: np.ndarray  # (k,) s, the commanded impacts in the window, sorted
    first: int | None  # index into onsets of the note's first impact
    saturated_s: float  # under the starting gains


@dataclass(frozen=True, eq=False)
class Tuning:
    table: GainTable
    before: Preview
    after: Preview
    strokes: dict  # stroke name → {"notes", "cost_before", "cost_after", "evaluations"}


def tune(
    compilation: Compilation | ArmCompilation,
    plant: Plant,
    arm: Arm,
    max_evaluations: int = MAX_EVALUATIONS,
    progress=None,
) -> Tuning:
    """Gains per stroke of ``compilation`` on ``plant``; ``progress(name)`` per stroke."""
    start = Gains(plant.kp, plant.ki, plant.kd)
    before = preview(compilation, plant, GainTable(start, {}), arm=arm)
    context = _context(compilation, plant, arm, before)
    tuned, record = {}, {}
    for name, windows in _windows_by_stroke(compilation, context, before).items():
        if progress:
            progress(name)
        gains, info = _tune_stroke(windows, context, start, max_evaluations)
        record[name] = info
        if gains != start:
            tuned[name] = gains
    table = GainTable(start, tuned)
    after = preview(compilation, plant, table, arm=arm)
    figures = _figures(before, after, record)
    return Tuning(replace(table, figures=figures), before, after, record)


@dataclass(frozen=True, eq=False)
class _Context:
    plant: Plant
    arm: Arm
    reference: np.ndarray
    feedforward: np.ndarray | None
    rate: float
    heads: list[HeadChange] | None  # a kit arm's head schedule, loop ticks; None: arm.head

    def heads_from(self, start: int, stop: int) -> list[HeadChange] | None:
        """The head schedule of loop ticks [start, stop), its ticks from ``start``."""
        if not self.heads:
            return None
        ticks = [h.tick for h in self.heads]
        first = max(int(np.searchsorted(ticks, start, side="right")) - 1, 0)
        out = [HeadChange(0, self.heads[first].head, self.heads[first].restitution)]
        for h in self.heads[first + 1 :]:
            if h.tick >= stop:
                break
            out.append(HeadChange(h.tick - start, h.head, h.restitution))
        return out


def _context(
    compilation: Compilation | ArmCompilation, plant: Plant, arm: Arm, before: Preview
) -> _Context:
    stream = compilation.stream
    repeat = loop_repeat(plant, stream)
    ff = None
    if plant.feedforward:
        impacts = np.array([o.time for o in stream.onsets], dtype=float)
        ff = np.repeat(reference_torque(stream.angles, stream.rate, plant, arm, impacts), repeat)
    heads = None
    if isinstance(compilation, ArmCompilation):
        heads = head_schedule(compilation, repeat)
    return _Context(plant, arm, before.reference, ff, plant.rate, heads)


def _windows_by_stroke(
    compilation: Compilation | ArmCompilation, ctx: _Context, before: Preview
) -> dict:
    """Stroke name → its notes' windows, each with the loop state of the ``before`` run."""
    stream = compilation.stream
    repeat = loop_repeat(ctx.plant, stream)
    owner = np.repeat(owners(stream), repeat)
    onset_times = np.array(sorted(o.time for o in stream.onsets))
    spans = {}
    for note in compilation.program.notes:
        ticks = np.flatnonzero(owner == note.index)
        if len(ticks) == 0:
            continue
        mine = sorted(o.time for o in stream.onsets if o.note == note.index)
        stop = int(ticks[-1]) + 1
        if mine:
            stop = min(stop, math.ceil((mine[-1] + TAIL) * ctx.rate))
        spans[note.index] = (note.stroke, int(ticks[0]), max(stop, int(ticks[0]) + 1), mine)
    states = _states_at(ctx, before, sorted(s[1] for s in spans.values()))
    out: dict[str, list[Window]] = {}
    for index, (stroke, a, b, mine) in sorted(spans.items()):
        inside = onset_times[(onset_times >= a / ctx.rate) & (onset_times < b / ctx.rate)]
        first = int(np.searchsorted(inside, mine[0])) if mine else None
        saturated = float(before.trace.saturated[a:b].sum()) / ctx.rate
        out.setdefault(stroke, []).append(Window(index, a, b, states[a], inside, first, saturated))
    return out


def _states_at(ctx: _Context, before: Preview, ticks: list[int]) -> dict[int, LoopState]:
    """The ``before`` run's loop state at each of ``ticks``, by re-running it piece by piece."""
    plant = ctx.plant
    state = resting_state(
        float(ctx.reference[0]), plant, ctx.arm, plant.ki, ctx.feedforward is not None
    )
    states, at = {}, 0
    changes = [GainChange(0, plant.kp, plant.ki, plant.kd)]
    for tick in ticks:
        if tick > at:
            ff = ctx.feedforward[at:tick] if ctx.feedforward is not None else None
            heads = ctx.heads_from(at, tick)
            state = simulate(
                ctx.reference[at:tick], plant, ctx.arm, ff, changes, state, heads=heads
            ).state
            at = tick
        states[tick] = state
    return states


def _tune_stroke(windows: list[Window], ctx: _Context, start: Gains, evaluations: int):
    x0 = np.log10(start.as_tuple())
    bounds = [(x + math.log10(lo), x + math.log10(hi)) for x, (lo, hi) in
              zip(x0, BOUNDS.values(), strict=True)]  # fmt: skip
    simplex = np.vstack([x0, x0 + np.diag([SIMPLEX_STEP] * 3)])
    simplex = np.clip(simplex, [b[0] for b in bounds], [b[1] for b in bounds])
    cost = _Cost(windows, ctx)
    base = float(cost(x0))
    result = minimize(cost, x0, method="Nelder-Mead", bounds=bounds,
                      options={"initial_simplex": simplex, "maxfev": evaluations,
                               "xatol": 0.01, "fatol": 1e-3})  # fmt: skip
    info = {"notes": len(windows), "cost_before": base, "cost_after": base,
            "evaluations": cost.calls}  # fmt: skip
    if result.fun < base:
        info["cost_after"] = float(result.fun)
        return Gains(*map(float, 10.0 ** np.asarray(result.x))), info
    return start, info


class _Cost:
    """The search's objective over one stroke's windows (see the module docstring)."""

    def __init__(self, windows: list[Window], ctx: _Context):
        self.windows, self.ctx, self.calls = windows, ctx, 0

    def __call__(self, x: np.ndarray) -> float:
        self.calls += 1
        kp, ki, kd = (float(v) for v in 10.0 ** np.asarray(x))
        ctx = self.ctx
        pole = largest_pole(ctx.plant, ctx.arm, kp, ki, kd)
        if pole >= 1.0:
            return UNSTABLE_COST * pole
        total, squares, ticks = 0.0, 0.0, 0
        for w in self.windows:
            ref = ctx.reference[w.start : w.stop]
            ff = ctx.feedforward[w.start : w.stop] if ctx.feedforward is not None else None
            trace = simulate(ref, ctx.plant, ctx.arm, ff, [GainChange(0, kp, ki, kd)], w.state,
                             w.start / ctx.rate, ctx.heads_from(w.start, w.stop))  # fmt: skip
            if trace.unstable:
                return UNSTABLE_COST
            total += self._first_hit(w, trace)
            excess = trace.saturated.sum() / ctx.rate - w.saturated_s - SATURATION_SLACK
            total += SATURATION_COST * max(0.0, excess)
            squares += float(np.sum((ref - trace.angle) ** 2))
            ticks += len(ref)
        rms = math.sqrt(squares / max(ticks, 1))
        return total / len(self.windows) + (rms / ERROR_SCALE) ** 2

    @staticmethod
    def _first_hit(w: Window, trace) -> float:
        if w.first is None:
            return 0.0
        match = _match(w.onsets, trace.impact_times)
        if w.first not in match:
            return MISS_COST
        lag = trace.impact_times[match[w.first]] - w.onsets[w.first]
        return (lag / LAG_SCALE) ** 2


def _figures(before: Preview, after: Preview, record: dict) -> dict:
    keys = ("tracking_rms_rad", "max_error_rad", "misses", "first_hit_lag_rms_ms",
            "worst_lag_ms", "saturated_ms", "onsets_struck")  # fmt: skip
    summary = {
        "before": {k: before.summary[k] for k in keys},
        "after": {k: after.summary[k] for k in keys},
    }
    strokes = {}
    for name, info in record.items():
        strokes[name] = {
            "notes": info["notes"],
            "before": _stroke_figures(before, name),
            "after": _stroke_figures(after, name),
        }
    return {"summary": summary, "stroke": strokes}


def _stroke_figures(run: Preview, name: str) -> dict:
    notes = [n for n in run.notes if n.stroke == name]
    lags = [n.lag_ms for n in notes if n.lag_ms is not None]
    return {
        "misses": sum(n.hit is False for n in notes),
        "first_hit_lag_rms_ms": math.sqrt(sum(v * v for v in lags) / len(lags)) if lags else None,
        "saturated_ms": sum(n.saturated_ms for n in notes),
    }
