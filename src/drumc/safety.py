"""Verify: the safety envelope a stream must satisfy before anything is written.

Checks, on the assembled samples at the controller rate:

floor
    no sample below the drumhead angle (the orchestra's drum, ``Program.head``,
    whatever strokes the score plays); the stick cannot go through the head.
limits
    every sample within the controller's ``min_angle``..``max_angle``.
speed
    |Δθ| · rate ≤ ``max_speed`` between every pair of samples, and at every
    impact the exact speed the stick arrives with and leaves with.
jump
    the same bound where two pieces of the stream join (a note, a rest, a
    preparation): a step there means the pieces do not meet.
accel
    |second difference| · rate² ≤ ``max_accel`` away from impacts.  A
    second difference whose stencil holds an impact is replaced by the
    impact check below: the kink there is the head's rebound, not the motor.
impact
    at an impact the head only returns ω_after = −c·ω_before; whatever the
    stream asks beyond that, the motor must supply within one tick:
    |v_after + c·v_before| · rate ≤ ``max_accel``.  v_before and v_after are
    the stream's own one-sided velocities at the impact: the secant from the
    impact point (t_i, head) to the latest sample at least ``SECANT_GAP``
    ticks before it (or the previous impact, if that is later; 0 before the
    stream starts), and likewise after it.  So a reversed stroke, which
    leaves the head 1/c times faster than it arrives, is charged
    (1/c − c)·ω·rate, and a stroke that starts moving at an impact from a
    stick at rest is charged the whole jump.  The secants average over at
    most 1.25 ticks, so the figure also holds at most about 0.6 times the
    stream's own acceleration next to the head: the check errs on the safe side.

Every violation is blamed on the score item that owns the offending samples
(a preparation belongs to the note it prepares, a hold to the item before
it); one error per check and item, all raised together.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .assemble import Assembly, Segment
from .errors import SafetyError, in_source_order, raise_collected
from .limits import ANGLE_ROUNDOFF
from .stream import MotorStream

# Ticks: the one-sided secants at an impact reach at least this far, so an impact
# just after a sample does not divide a rounding error by a tiny time.
SECANT_GAP = 0.25
LIMIT_TOLERANCE = 1e-9  # relative slack on speed and acceleration bounds
MAX_REPORTED = 100  # violations listed in full; the rest are counted


@dataclass(frozen=True, eq=False)
class Verdict:
    """Outcome of the envelope check, with the figures build prints."""

    floor: float
    lowest: float
    highest: float
    peak_speed: float  # rad/s, sampled and at impacts
    peak_accel: float  # rad/s², away from impacts
    peak_impact_accel: float  # rad/s², the motor's share at impacts
    max_speed: float
    max_accel: float
    errors: tuple[SafetyError, ...]

    @property
    def ok(self) -> bool:
        return not self.errors

    def summary(self) -> str:
        head = "ok" if self.ok else f"{len(self.errors)} violation(s)"
        floor = f" (head {self.floor:.4f})" if math.isfinite(self.floor) else ""
        return (
            f"{head}: angles {self.lowest:.4f}..{self.highest:.4f} rad{floor}, "
            f"peak speed {self.peak_speed:.1f} of {self.max_speed:g} rad/s, "
            f"peak accel {self.peak_accel:.0f} of {self.max_accel:g} rad/s² away from impacts, "
            f"{self.peak_impact_accel:.0f} at impacts (beyond the head's rebound)"
        )


def check(assembly: Assembly) -> Verdict:
    """Run every check; never raises for violations (see ``verify``)."""
    stream, c = assembly.stream, assembly.stream.controller
    theta = stream.angles
    if len(theta) == 0:
        return Verdict(assembly.floor, 0.0, 0.0, 0.0, 0.0, 0.0, c.max_speed, c.max_accel, ())
    starts = np.array([s.start for s in assembly.segments], dtype=int)
    speed, accel = _finite_differences(theta, c.rate)
    accel[_near_impacts(stream, len(accel))] = 0.0
    joins = np.zeros(len(speed), dtype=bool)
    inner = starts[(starts > 0) & (starts <= len(speed))]
    joins[inner - 1] = True
    report = _Reporter(assembly, starts)
    if math.isfinite(assembly.floor):
        report.low(theta < assembly.floor - ANGLE_ROUNDOFF, theta, "floor", assembly.floor)
    report.low(theta < c.min_angle - ANGLE_ROUNDOFF, theta, "min_angle", c.min_angle)
    report.high(theta > c.max_angle + ANGLE_ROUNDOFF, theta, c.max_angle)
    too_fast = speed > c.max_speed * (1 + LIMIT_TOLERANCE)
    jumps = np.flatnonzero(too_fast & joins)
    # A jump is reported once, not again as the acceleration it implies.
    if len(accel):
        accel[np.clip(np.concatenate([jumps - 1, jumps]), 0, len(accel) - 1)] = 0.0
    report.bound(too_fast & joins, speed, 1, "jump", c.max_speed)
    report.bound(too_fast & ~joins, speed, 1, "speed", c.max_speed)
    report.bound(accel > c.max_accel * (1 + LIMIT_TOLERANCE), accel, 1, "accel", c.max_accel)
    impact_speed, impact_accel = _impact_figures(stream)
    report.impacts(impact_speed, "speed", c.max_speed)
    report.impacts(impact_accel, "accel", c.max_accel)
    return Verdict(
        assembly.floor,
        float(theta.min()),
        float(theta.max()),
        max(float(speed.max(initial=0.0)), float(impact_speed.max(initial=0.0))),
        float(accel.max(initial=0.0)),
        float(impact_accel.max(initial=0.0)),
        c.max_speed,
        c.max_accel,
        report.collected(),
    )


def verify(assembly: Assembly) -> Verdict:
    """``check``, then raise every violation together (``raise_collected``)."""
    verdict = check(assembly)
    raise_collected(list(verdict.errors))
    return verdict


def _finite_differences(theta: np.ndarray, rate: int) -> tuple[np.ndarray, np.ndarray]:
    """|velocity| (n−1,) and |acceleration| (n−2,), computed in place (streams are large)."""
    velocity = np.diff(theta)
    velocity *= rate
    accel = np.diff(velocity)
    np.abs(accel, out=accel)
    accel *= rate
    np.abs(velocity, out=velocity)
    return velocity, accel


def _impact_figures(stream: MotorStream) -> tuple[np.ndarray, np.ndarray]:
    """Per onset (k,): the exact speed at the head (arriving or leaving, rad/s)
    and the motor's share of the reversal (rad/s², see the module doc)."""
    onsets, head = stream.onsets, stream.head
    if not onsets or not math.isfinite(head):
        return np.zeros(len(onsets)), np.zeros(len(onsets))
    t = np.array([o.time for o in onsets])
    arrive = np.array([o.speed for o in onsets])
    leave = np.array([o.rebound or 0.0 for o in onsets])
    c = np.array([o.restitution for o in onsets])
    # A kit's arm meets each drum at its own head angle.
    heads = np.array([head if o.head is None else o.head for o in onsets])
    v_before, v_after = impact_velocities(stream.angles, t, heads, stream.rate)
    share = np.abs(v_after + c * v_before) * stream.rate
    return np.maximum(arrive, leave), share


def impact_velocities(
    theta: np.ndarray, times: np.ndarray, head: float | np.ndarray, rate: int
) -> tuple[np.ndarray, np.ndarray]:
    """The stream's one-sided velocities (k,) rad/s just before and after each impact.

    ``times`` (k,) s, increasing.  Each is the secant between the impact point
    (t, head) (``head``: one angle, or (k,) per impact) and the nearest knot at
    least ``SECANT_GAP`` ticks away on its
    side: a sample, or a neighbouring impact (at the head) if that is nearer.
    Before the first sample and after the last the arm is at rest (0).
    """
    n, dt = len(theta), 1.0 / rate
    prev_hit = np.concatenate([[-np.inf], times[:-1]])
    next_hit = np.concatenate([times[1:], [np.inf]])
    before = np.floor((times - SECANT_GAP * dt) * rate).astype(np.int64)
    after = np.ceil((times + SECANT_GAP * dt) * rate).astype(np.int64)
    v_before = _secant(theta, times, head, before, prev_hit, dt, valid=before >= 0)
    v_after = _secant(theta, times, head, after, next_hit, dt, valid=after < n)
    return v_before, v_after


def _secant(theta, times, head, sample, hit, dt, valid) -> np.ndarray:
    """(θ_knot − head)/(t_knot − t) per impact, the knot being ``sample`` or ``hit``."""
    t_sample = sample * dt
    use_hit = np.abs(hit - times) < np.abs(t_sample - times)
    knot_t = np.where(use_hit, hit, t_sample)
    knot_theta = np.where(use_hit, head, theta[np.clip(sample, 0, len(theta) - 1)])
    with np.errstate(divide="ignore", invalid="ignore"):
        v = (knot_theta - head) / (knot_t - times)
    return np.where(valid | use_hit, np.nan_to_num(v, nan=0.0, posinf=0.0, neginf=0.0), 0.0)


def _owner_of(starts: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """Index of the segment owning each sample index in ``samples``."""
    return np.searchsorted(starts, samples, side="right") - 1


def _near_impacts(stream, n_accel: int) -> np.ndarray:
    """Indices into the (n−2,) accel array whose 3-sample stencil contains an impact."""
    if not stream.onsets:
        return np.empty(0, dtype=int)
    p = np.array([o.time for o in stream.onsets]) * stream.rate
    centres = np.floor(p)[:, None] + np.arange(-1, 3)[None, :]
    centres = centres[np.abs(centres - p[:, None]) <= 1 + 1e-9].astype(int)
    # accel[j] is centred on sample j + 1.
    j = centres - 1
    return j[(j >= 0) & (j < n_accel)]


class _Reporter:
    """Turns violation masks into one SafetyError per (check, score item)."""

    def __init__(self, assembly: Assembly, starts: np.ndarray):
        self.segments = assembly.segments
        self.onsets = assembly.stream.onsets
        self.rate = assembly.stream.rate
        self.starts = starts
        self.n = len(assembly.stream.angles)
        self.errors: list[SafetyError] = []

    def low(self, mask, theta, what, bound) -> None:
        where = "below the drumhead" if what == "floor" else "below the joint limit min_angle"
        for seg, i in self._worst(mask, theta, 0, sign=-1.0):
            self._add(
                seg,
                f"drives the stick to {theta[i]:.4f} rad at {i / self.rate:.3f} s, "
                f"{where} at {bound:.4f} rad",
            )

    def high(self, mask, theta, bound) -> None:
        for seg, i in self._worst(mask, theta, 0):
            self._add(
                seg,
                f"drives the stick to {theta[i]:.4f} rad at {i / self.rate:.3f} s, "
                f"above the joint limit max_angle {bound:.4f} rad",
            )

    def bound(self, mask, values, offset, what, bound) -> None:
        for seg, i in self._worst(mask, values, offset):
            t = (i + offset) / self.rate
            if what == "jump":
                text = (
                    f"jumps by {values[i] / self.rate:.4f} rad between samples at {t:.3f} s "
                    f"(the pieces before and after it do not meet)"
                )
            elif what == "speed":
                text = (
                    f"moves at {values[i]:.1f} rad/s at {t:.3f} s, faster than the "
                    f"controller's max_speed {bound:g} rad/s"
                )
            else:
                text = (
                    f"accelerates at {values[i]:.0f} rad/s² at {t:.3f} s, beyond the "
                    f"controller's max_accel {bound:g} rad/s²"
                )
            self._add(seg, text)

    def _worst(self, mask, values, offset, sign=1.0):
        """(segment, index) of the worst violation per responsible item."""
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return []
        seg_ids = _owner_of(self.starts, np.minimum(idx + offset, self.n - 1))
        # Worst first within each segment: one sort, no per-segment scans.
        order = np.lexsort((-sign * values[idx], seg_ids))
        firsts = order[np.unique(seg_ids[order], return_index=True)[1]]
        worst: dict[tuple, tuple[Segment, int]] = {}
        for seg_id, i in zip(seg_ids[firsts].tolist(), idx[firsts].tolist(), strict=True):
            seg = self.segments[seg_id]
            key = (seg.note if seg.note is not None else seg.label, seg.span)
            if key not in worst or sign * values[i] > sign * values[worst[key][1]]:
                worst[key] = (seg, i)
        return list(worst.values())

    def impacts(self, values: np.ndarray, what: str, bound: float) -> None:
        """One error per note for its worst impact beyond ``bound``."""
        worst: dict[int, int] = {}
        for i in np.flatnonzero(values > bound * (1 + LIMIT_TOLERANCE)).tolist():
            note = self.onsets[i].note
            if note not in worst or values[i] > values[worst[note]]:
                worst[note] = i
        for i in worst.values():
            o = self.onsets[i]
            if what == "speed":
                text = (
                    f"strikes the head at {values[i]:.1f} rad/s at {o.time:.3f} s (arriving "
                    f"or rebounding), faster than the controller's max_speed {bound:g} rad/s"
                )
            else:
                text = (
                    f"asks the motor for {values[i]:.0f} rad/s² at its impact at {o.time:.3f} s, "
                    f"beyond what the head's rebound (c = {o.restitution:g}) gives and beyond "
                    f"the controller's max_accel {bound:g} rad/s²"
                )
            self.errors.append(SafetyError(f"'{o.stroke}' {text}", o.span))

    def collected(self) -> tuple[SafetyError, ...]:
        """The errors, capped at MAX_REPORTED so a broken long score stays readable."""
        errors = in_source_order(self.errors)
        if len(errors) <= MAX_REPORTED:
            return tuple(errors)
        more = SafetyError(f"... and {len(errors) - MAX_REPORTED} more safety violations not shown")
        return (*errors[:MAX_REPORTED], more)

    def _add(self, seg: Segment, text: str) -> None:
        if seg.kind == "prep":
            who = f"the preparation for '{seg.label}'"
        elif seg.kind == "hold":
            who = f"the stick's wait next to '{seg.label}'"
        else:
            who = f"'{seg.label}'"
        self.errors.append(SafetyError(f"{who} {text}", seg.span))
