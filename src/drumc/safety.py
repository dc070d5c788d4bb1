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
from .stream import BLOCK, ArraySamples, MotorStream, Samples

# Ticks: the one-sided secants at an impact reach at least this far, so an impact
# just after a sample does not divide a rounding error by a tiny time.
SECANT_GAP = 0.25
LIMIT_TOLERANCE = 1e-9  # relative slack on speed and acceleration bounds
MAX_REPORTED = 100  # violations listed in full; the rest are counted
# The checks of single samples and their differences, in the order they are reported.
SAMPLE_CHECKS = ("floor", "min_angle", "max_angle", "jump", "speed", "accel")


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


# Impacts whose figures are worked out together: the sample lookups of a group (a few
# arrays per piece it touches) stay a few MB, and each impact's figures do not depend on it.
IMPACT_GROUP = 8192


def check(assembly: Assembly, block: int = BLOCK) -> Verdict:
    """Run every check; never raises for violations (see ``verify``).

    The samples are read ``block`` at a time: each block also reads the two
    samples after it, so every difference and every stencil that straddles a
    block edge is checked exactly once, and the verdict (figures and errors)
    is the same for any block size.
    """
    stream, c = assembly.stream, assembly.stream.controller
    n = stream.length
    if n == 0:
        return Verdict(assembly.floor, 0.0, 0.0, 0.0, 0.0, 0.0, c.max_speed, c.max_accel, ())
    starts = np.array([s.start for s in assembly.segments], dtype=int)
    report = _Reporter(assembly, starts)
    impacts = _ImpactGrid(stream)
    peaks = _Peaks()
    for lo in range(0, n, block):
        _check_block(stream, assembly.floor, lo, min(lo + block, n), starts, impacts, report, peaks)
    impact_speed, impact_accel = _impact_figures(stream, min(block, IMPACT_GROUP))
    report.impacts(impact_speed, "speed", c.max_speed)
    report.impacts(impact_accel, "accel", c.max_accel)
    return Verdict(
        assembly.floor,
        peaks.lowest,
        peaks.highest,
        max(peaks.speed, float(impact_speed.max(initial=0.0))),
        peaks.accel,
        float(impact_accel.max(initial=0.0)),
        c.max_speed,
        c.max_accel,
        report.collected(),
    )


@dataclass
class _Peaks:
    """Running extremes over the blocks read so far."""

    lowest: float = math.inf
    highest: float = -math.inf
    speed: float = 0.0
    accel: float = 0.0


def _check_block(stream, floor, lo, hi, starts, impacts, report, peaks) -> None:
    """Samples lo..hi, speeds lo..hi and accelerations lo..hi (each indexed by its first sample)."""
    c, n = stream.controller, stream.length
    theta = stream.samples.angles(lo, min(hi + 2, n))
    own = theta[: hi - lo]
    speed, accel = _finite_differences(theta, c.rate)
    # Speeds lo..hi and, for the jump next to it, the one at hi; accelerations lo..hi.
    speed, accel = speed[: hi - lo + 1], accel[: hi - lo]
    accel[impacts.near(lo, len(accel))] = 0.0
    # Speed i is a join when a segment starts at sample i + 1 (starts are increasing).
    joins = np.zeros(len(speed), dtype=bool)
    inner = starts[
        np.searchsorted(starts, lo + 1) : np.searchsorted(starts, lo + len(speed), "right")
    ]
    joins[inner - 1 - lo] = True
    too_fast = speed > c.max_speed * (1 + LIMIT_TOLERANCE)
    jumps = np.flatnonzero(too_fast & joins)
    # A jump is reported once, not again as the acceleration it implies.
    if len(accel):
        accel[np.clip(np.concatenate([jumps - 1, jumps]), 0, len(accel) - 1)] = 0.0
    speed, too_fast, joins = speed[: hi - lo], too_fast[: hi - lo], joins[: hi - lo]
    if math.isfinite(floor):
        report.scan("floor", own < floor - ANGLE_ROUNDOFF, own, lo, 0, sign=-1.0)
    report.scan("min_angle", own < c.min_angle - ANGLE_ROUNDOFF, own, lo, 0, sign=-1.0)
    report.scan("max_angle", own > c.max_angle + ANGLE_ROUNDOFF, own, lo, 0)
    report.scan("jump", too_fast & joins, speed, lo, 1)
    report.scan("speed", too_fast & ~joins, speed, lo, 1)
    report.scan("accel", accel > c.max_accel * (1 + LIMIT_TOLERANCE), accel, lo, 1)
    peaks.lowest = min(peaks.lowest, float(own.min()))
    peaks.highest = max(peaks.highest, float(own.max()))
    peaks.speed = max(peaks.speed, float(speed.max(initial=0.0)))
    peaks.accel = max(peaks.accel, float(accel.max(initial=0.0)))


def verify(assembly: Assembly) -> Verdict:
    """``check``, then raise every violation together (``raise_collected``)."""
    verdict = check(assembly)
    raise_collected(list(verdict.errors))
    return verdict


def _finite_differences(theta: np.ndarray, rate: int) -> tuple[np.ndarray, np.ndarray]:
    """|velocity| (n−1,) and |acceleration| (n−2,), computed in place."""
    velocity = np.diff(theta)
    velocity *= rate
    accel = np.diff(velocity)
    np.abs(accel, out=accel)
    accel *= rate
    np.abs(velocity, out=velocity)
    return velocity, accel


def _impact_figures(stream: MotorStream, block: int = BLOCK) -> tuple[np.ndarray, np.ndarray]:
    """Per onset (k,): the exact speed at the head (arriving or leaving, rad/s)
    and the motor's share of the reversal (rad/s², see the module doc)."""
    onsets, head = stream.onsets, stream.head
    if not len(onsets) or not math.isfinite(head):
        return np.zeros(len(onsets)), np.zeros(len(onsets))
    leave = np.nan_to_num(onsets.rebounds, nan=0.0)
    # A kit's arm meets each drum at its own head angle.
    heads = onsets.heads(head)
    share = np.empty(len(onsets))
    # ``block`` onsets at a time, each group with its neighbours (the secants may end there).
    for lo in range(0, len(onsets), block):
        hi = min(lo + block, len(onsets))
        a, b = max(lo - 1, 0), min(hi + 1, len(onsets))
        v_before, v_after = impact_velocities(
            stream.samples, onsets.times[a:b], heads[a:b], stream.rate
        )
        keep = slice(lo - a, lo - a + hi - lo)
        c = onsets.restitutions[lo:hi]
        share[lo:hi] = np.abs(v_after[keep] + c * v_before[keep]) * stream.rate
    return np.maximum(onsets.speeds, leave), share


def impact_velocities(
    theta: np.ndarray | Samples, times: np.ndarray, head: float | np.ndarray, rate: int
) -> tuple[np.ndarray, np.ndarray]:
    """The stream's one-sided velocities (k,) rad/s just before and after each impact.

    ``theta``: the angles (n,), or a stream's ``samples``; ``times`` (k,) s,
    increasing.  Each is the secant between the impact point
    (t, head) (``head``: one angle, or (k,) per impact) and the nearest knot
    at least ``SECANT_GAP`` ticks away on its side: a sample, or a neighbouring
    impact (at the head) if that is nearer.
    Before the first sample and after the last the arm is at rest (0).
    """
    samples = ArraySamples(np.asarray(theta)) if isinstance(theta, np.ndarray) else theta
    n, dt = samples.length, 1.0 / rate
    prev_hit = np.concatenate([[-np.inf], times[:-1]])
    next_hit = np.concatenate([times[1:], [np.inf]])
    before = np.floor((times - SECANT_GAP * dt) * rate).astype(np.int64)
    after = np.ceil((times + SECANT_GAP * dt) * rate).astype(np.int64)
    v_before = _secant(samples, times, head, before, prev_hit, dt, valid=before >= 0)
    v_after = _secant(samples, times, head, after, next_hit, dt, valid=after < n)
    return v_before, v_after


def _secant(samples, times, head, sample, hit, dt, valid) -> np.ndarray:
    """(θ_knot − head)/(t_knot − t) per impact, the knot being ``sample`` or ``hit``."""
    t_sample = sample * dt
    use_hit = np.abs(hit - times) < np.abs(t_sample - times)
    knot_t = np.where(use_hit, hit, t_sample)
    at = samples.take(np.clip(sample, 0, samples.length - 1)) if samples.length else sample * 0.0
    knot_theta = np.where(use_hit, head, at)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = (knot_theta - head) / (knot_t - times)
    return np.where(valid | use_hit, np.nan_to_num(v, nan=0.0, posinf=0.0, neginf=0.0), 0.0)


def _owner_of(starts: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """Index of the segment owning each sample index in ``samples``."""
    return np.searchsorted(starts, samples, side="right") - 1


class _ImpactGrid:
    """Where impacts fall on the sample grid, for masking the accelerations they kink."""

    def __init__(self, stream: MotorStream):
        p = stream.onsets.times * stream.rate
        self.positions = np.sort(p)

    def near(self, lo: int, count: int) -> np.ndarray:
        """Indices into the block's accelerations (lo..lo + count, each centred on its
        index + 1) whose 3-sample stencil contains an impact."""
        p = self.positions
        p = p[np.searchsorted(p, lo - 2) : np.searchsorted(p, lo + count + 2, side="right")]
        centres = np.floor(p)[:, None] + np.arange(-1, 3)[None, :]
        centres = centres[np.abs(centres - p[:, None]) <= 1 + 1e-9].astype(int)
        # accel[j] is centred on sample j + 1.
        j = centres - 1 - lo
        return j[(j >= 0) & (j < count)]


class _Reporter:
    """Turns violation masks into one SafetyError per (check, score item)."""

    def __init__(self, assembly: Assembly, starts: np.ndarray):
        self.segments = assembly.segments
        self.onsets = assembly.stream.onsets
        self.controller = assembly.stream.controller
        self.floor = assembly.floor
        self.rate = assembly.stream.rate
        self.starts = starts
        self.n = assembly.stream.length
        self.errors: list[SafetyError] = []
        # Per check, the worst violation so far of each score item: (segment, index, value).
        self.worst: dict[str, dict[tuple, tuple[Segment, int, float]]] = {
            check: {} for check in SAMPLE_CHECKS
        }

    def scan(self, check: str, mask, values, start: int, offset: int, sign=1.0) -> None:
        """Keep each item's worst violation of ``check`` in one block.

        mask, values: (m,) over indices start..start + m; ``offset`` 1 for a
        difference, whose owner is the sample it ends on.  Ties go to the earliest.
        """
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return
        seg_ids = _owner_of(self.starts, np.minimum(idx + start + offset, self.n - 1))
        # Worst first within each segment: one sort, no per-segment scans.
        order = np.lexsort((-sign * values[idx], seg_ids))
        firsts = order[np.unique(seg_ids[order], return_index=True)[1]]
        worst = self.worst[check]
        for seg_id, i in zip(seg_ids[firsts].tolist(), idx[firsts].tolist(), strict=True):
            seg = self.segments[seg_id]
            key = (seg.note if seg.note is not None else seg.label, seg.span)
            value = float(values[i])
            if key not in worst or sign * value > sign * worst[key][2]:
                worst[key] = (seg, i + start, value)

    def _sample_errors(self) -> None:
        """The worst violation of each sample check and item, in check order."""
        c = self.controller
        for check in SAMPLE_CHECKS:
            for seg, i, value in self.worst[check].values():
                self._add(seg, self._text(check, i, value, c))

    def _text(self, check: str, i: int, value: float, c) -> str:
        if check in ("floor", "min_angle", "max_angle"):
            where = {
                "floor": f"below the drumhead at {self.floor:.4f} rad",
                "min_angle": f"below the joint limit min_angle at {c.min_angle:.4f} rad",
                "max_angle": f"above the joint limit max_angle {c.max_angle:.4f} rad",
            }[check]
            return f"drives the stick to {value:.4f} rad at {i / self.rate:.3f} s, {where}"
        t = (i + 1) / self.rate
        if check == "jump":
            return (
                f"jumps by {value / self.rate:.4f} rad between samples at {t:.3f} s "
                f"(the pieces before and after it do not meet)"
            )
        if check == "speed":
            return (
                f"moves at {value:.1f} rad/s at {t:.3f} s, faster than the "
                f"controller's max_speed {c.max_speed:g} rad/s"
            )
        return (
            f"accelerates at {value:.0f} rad/s² at {t:.3f} s, beyond the "
            f"controller's max_accel {c.max_accel:g} rad/s²"
        )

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
        impact_errors, self.errors = self.errors, []
        self._sample_errors()
        errors = in_source_order(self.errors + impact_errors)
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
