"""Tails give way: moves between strokes, and where a ringing stroke is cut.

A move joins the stick's state where one piece of the stream stops to the
state where the next begins.  It is the quintic that matches angle, velocity
and acceleration where it leaves and angle and velocity where it arrives
(arriving with no acceleration: the next stroke's own gravity and grip take
over from its first sample): from a stick at rest to a stroke dropped from
rest it is the classic ``10u³ − 15u⁴ + 6u⁵`` curve, and from a stick cut
mid-bounce it carries the stick's own velocity on, so the stream has no kink
at the cut.

Both ends are read from the samples themselves (one-sided differences at
the controller rate; second order for the arriving velocity, see
``arriving``), and a move is accepted on the differences the safety check
(``drumc.safety``) measures: a move that fits here passes there.  A move fits when
every sample it adds stays in the envelope (above the drumhead, inside the
joint limits) and every first and second difference touching it stays within
``max_speed`` and ``max_accel`` (less ``LIMIT_MARGIN``).

A cut keeps a stroke's samples up to a sample ``j`` and moves on from there;
``cut_point`` tries the latest ``j`` first, so a tail rings as long as the
next note allows.  A cut never falls in the three samples around an impact
(the differences there would measure the head's rebound, not the stick's
flight) and never before the sample the caller says must be kept (the
stroke's anchor impact).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .controller import Controller
from .limits import ANGLE_ROUNDOFF
from .physics.restore import MIN_JERK_PEAK_ACCEL, MIN_JERK_PEAK_SPEED

LIMIT_MARGIN = 0.02  # a move uses at most 98 % of max_speed and max_accel
MAX_MOVE_S = 10.0  # no move is searched beyond this: the error says what it would need
MAX_HOLD_CUTS = 64  # cut samples tried before a rest (each one searches a move's length)


@dataclass(frozen=True, slots=True)
class Envelope:
    """What a move may do: angles in [low, high] rad, speed and acceleration bounds."""

    rate: int
    low: float
    high: float
    max_speed: float
    max_accel: float

    @classmethod
    def of(cls, controller: Controller, floor: float) -> Envelope:
        low = max(floor, controller.min_angle)
        speed = controller.max_speed * (1 - LIMIT_MARGIN)
        accel = controller.max_accel * (1 - LIMIT_MARGIN)
        return cls(controller.rate, low, controller.max_angle, speed, accel)


@dataclass(frozen=True, slots=True)
class State:
    """The stick at one sample: angle rad, velocity rad/s, acceleration rad/s²."""

    angle: float
    speed: float
    accel: float


def leaving(samples: np.ndarray, rate: int) -> State:
    """The state at the last of ``samples`` (≥ 1), by backward differences."""
    x = np.concatenate([np.full(3, samples[0]), samples])[-3:]
    return State(float(x[2]), (x[2] - x[1]) * rate, (x[2] - 2 * x[1] + x[0]) * rate * rate)


def arriving(samples: np.ndarray, rate: int) -> State:
    """The state at the first of ``samples`` (≥ 1), by forward differences.

    The velocity is the second-order difference, exact for a stroke dropped
    from rest: the first-order one reads such a stroke as already falling, and
    a move arriving with that velocity would swing above its start (beyond
    ``max_angle`` when the stroke starts there).
    """
    x = np.concatenate([samples, np.full(3, samples[-1])])[:3]
    speed = (4 * x[1] - 3 * x[0] - x[2]) * rate / 2
    return State(float(x[0]), speed, (x[2] - 2 * x[1] + x[0]) * rate * rate)


def move(a: State, b: State, steps: int, rate: int) -> np.ndarray:
    """(steps − 1,) samples strictly between ``a`` (sample 0) and ``b`` (sample ``steps``)."""
    T = steps / rate
    h = b.angle - a.angle
    c3 = (20 * h - (8 * b.speed + 12 * a.speed) * T - (3 * a.accel - b.accel) * T * T) / (2 * T**3)
    c4 = (-30 * h + (14 * b.speed + 16 * a.speed) * T + (3 * a.accel - 2 * b.accel) * T * T) / (
        2 * T**4
    )
    c5 = (12 * h - 6 * (b.speed + a.speed) * T + (b.accel - a.accel) * T * T) / (2 * T**5)
    t = np.arange(1, steps) / rate
    return a.angle + t * (a.speed + t * (a.accel / 2 + t * (c3 + t * (c4 + t * c5))))


def fits(before: np.ndarray, path: np.ndarray, after: np.ndarray, env: Envelope) -> bool:
    """Whether ``path`` between the last two of ``before`` and the first two of ``after``
    stays in the envelope with every difference touching it within the limits."""
    if len(path) and (path.min() < env.low - ANGLE_ROUNDOFF or path.max() > env.high):
        return False
    seq = np.concatenate([before[-2:], path, after[:2]])
    d1 = np.abs(np.diff(seq)[1:-1]) * env.rate
    d2 = np.abs(np.diff(seq, 2)) * env.rate * env.rate
    return bool((d1 <= env.max_speed).all() and (d2 <= env.max_accel).all())


def rest_to_rest_seconds(distance: float, controller: Controller) -> float:
    """The shortest move from rest to rest over ``distance`` rad (the quintic
    ``10u³ − 15u⁴ + 6u⁵``) within the controller's limits less LIMIT_MARGIN."""
    d, keep = abs(distance), 1 - LIMIT_MARGIN
    return max(
        MIN_JERK_PEAK_SPEED * d / (controller.max_speed * keep),
        math.sqrt(MIN_JERK_PEAK_ACCEL * d / (controller.max_accel * keep)),
    )


def join(before: np.ndarray, after: np.ndarray, steps: int, env: Envelope) -> np.ndarray | None:
    """The move of ``steps`` − 1 samples from the end of ``before`` to the start of
    ``after``, or None if it does not fit."""
    end = arriving(after, env.rate)
    # The next stroke's own acceleration (gravity, the grip) starts at its first
    # sample: the move arrives with none, or a slow controller could never match it.
    end = State(end.angle, end.speed, 0.0)
    path = move(leaving(before, env.rate), end, steps, env.rate)
    return path if fits(before, path, after, env) else None


def shortest_join(
    before: np.ndarray, after: np.ndarray, env: Envelope, lo: int = 1, hi: int | None = None
) -> int | None:
    """The fewest ``steps`` in [lo, hi] whose ``join`` fits, or None.

    Steps are tried at a growing stride, then one by one back from the first
    that fits (feasibility is not monotone from a moving state, so the stride
    stays short: one sample in sixteen).
    """
    hi = int(MAX_MOVE_S * env.rate) if hi is None else hi
    distance = abs(float(after[0]) - float(before[-1]))
    steps = max(lo, 1, math.floor(distance / env.max_speed * env.rate))
    tried = steps - 1
    while steps <= hi:
        if join(before, after, steps, env) is not None:
            for fewer in range(tried + 1, steps):
                if join(before, after, fewer, env) is not None:
                    return fewer
            return steps
        tried = steps
        steps += max(1, steps // 16)
    return None


def cut_point(
    samples: np.ndarray,
    impacts: np.ndarray,
    keep: int,
    stop: int,
    after: np.ndarray,
    env: Envelope,
) -> tuple[int, np.ndarray] | None:
    """The latest cut ``j`` in [keep, stop] of ``samples`` and the move that joins
    ``samples[:j]`` to ``after``, which begins at sample ``stop``; None if none fits.

    ``impacts``: the stroke's impact times in samples (fractional, increasing).
    """
    for j in _candidates(impacts, keep, min(stop, len(samples))):
        path = join(samples[max(0, j - 3) : j], after, stop - j + 1, env)
        if path is not None:
            return j, path
    return None


def _candidates(impacts: np.ndarray, keep: int, latest: int) -> Iterable[int]:
    """Cut samples from ``latest`` down to ``keep`` (≥ 1), skipping those near an impact."""
    for j in range(latest, max(keep, 1) - 1, -1):
        k = np.searchsorted(impacts, j - 3, side="right")
        if k < len(impacts) and impacts[k] < j + 1:
            continue
        yield j


def cut_to_hold(
    samples: np.ndarray,
    impacts: np.ndarray,
    keep: int,
    latest: int,
    limit: int,
    angle: float,
    env: Envelope,
) -> tuple[int, np.ndarray] | None:
    """The latest cut ``j`` in [keep, latest] from which a move reaches a hold at
    ``angle`` by sample ``limit`` (all relative to ``samples``), and that move."""
    hold = np.full(3, angle)
    for tried, j in enumerate(_candidates(impacts, keep, min(latest, len(samples)))):
        if tried >= MAX_HOLD_CUTS:
            break
        before = samples[max(0, j - 3) : j]
        steps = shortest_join(before, hold, env, hi=limit - j + 1)
        if steps is not None:
            path = join(before, hold, steps, env)
            assert path is not None  # shortest_join found that it fits
            return j, path
    return None


def earliest_cut(impacts: np.ndarray, keep: int, length: int) -> int:
    """The first sample at or after ``keep`` where a stroke may be cut (≤ ``length``)."""
    for j in range(max(keep, 1), length):
        if next(iter(_candidates(impacts, j, j)), None) == j:
            return j
    return length
