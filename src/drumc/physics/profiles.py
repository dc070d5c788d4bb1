"""Time profiles for the thumb's acceleration a_ext(t) and for gravity g(t).

Every profile is a frozen, hashable value (so it can key the stroke cache),
evaluates on arrays, and lists the times where it jumps or bends so the
integrator can stop there instead of stepping over a discontinuity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..limits import MIN_PULSE_PERIOD_S

SEGMENT_SHAPES = ("linear", "step", "exp")


class Profile:
    """Base of all profiles: ``p(t)`` for an array of times in seconds."""

    def __call__(self, t):
        raise NotImplementedError

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """Sorted times in (t0, t1) where the profile is not smooth."""
        raise NotImplementedError

    def __add__(self, other: Profile) -> Profile:
        return Sum((self, other))

    def at(self, t: float) -> float:
        """The profile's value at one time."""
        return float(self(np.asarray([t], dtype=float))[0])


@dataclass(frozen=True, slots=True)
class Constant(Profile):
    value: float

    def __post_init__(self) -> None:
        if not math.isfinite(self.value):
            raise ParameterError(f"constant profile must be finite, got {self.value!r}")

    def __call__(self, t):
        return np.full(np.shape(t), self.value, dtype=float)

    def breakpoints(self, t0, t1):
        return np.empty(0)


@dataclass(frozen=True, slots=True)
class Curve(Profile):
    """Breakpoint curve: ``points`` (t, value) with strictly increasing t.

    ``shapes[i]`` shapes the segment from point i to i+1: "linear", "step"
    (hold value i, jump at point i+1) or "exp" (Csound expseg: geometric
    interpolation, both ends non-zero and of one sign).  Before the first
    point the curve holds the first value, after the last the last value.
    """

    points: tuple[tuple[float, float], ...]
    shapes: tuple[str, ...] = ()  # () or omitted: every segment linear

    def __post_init__(self) -> None:
        if len(self.points) < 1:
            raise ParameterError("a curve needs at least one (time, value) point")
        times = [p[0] for p in self.points]
        if any(not math.isfinite(v) for p in self.points for v in p):
            raise ParameterError("curve points must be finite numbers")
        if any(b <= a for a, b in zip(times[:-1], times[1:], strict=True)):
            raise ParameterError(f"curve times must increase strictly, got {times}")
        shapes = self.shapes or ("linear",) * (len(self.points) - 1)
        if len(shapes) != len(self.points) - 1:
            raise ParameterError(
                f"a curve of {len(self.points)} points has {len(self.points) - 1} segments, "
                f"got {len(shapes)} shapes"
            )
        for i, shape in enumerate(shapes):
            if shape not in SEGMENT_SHAPES:
                raise ParameterError(
                    f"segment shape must be one of {SEGMENT_SHAPES}, got {shape!r}"
                )
            if shape == "exp":
                a, b = self.points[i][1], self.points[i + 1][1]
                if a == 0 or b == 0 or (a > 0) != (b > 0):
                    raise ParameterError(
                        f"an exp segment needs non-zero end values of one sign, got {a:g} -> {b:g}"
                    )
        object.__setattr__(self, "shapes", tuple(shapes))

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        times = np.array([p[0] for p in self.points])
        values = np.array([p[1] for p in self.points])
        out = np.interp(t, times, values)
        seg = np.clip(np.searchsorted(times, t, side="right") - 1, 0, max(len(times) - 2, 0))
        inside = (t >= times[0]) & (t < times[-1])
        for i, shape in enumerate(self.shapes):
            mask = inside & (seg == i)
            if shape == "step":
                out[mask] = values[i]
            elif shape == "exp":
                u = (t[mask] - times[i]) / (times[i + 1] - times[i])
                out[mask] = values[i] * (values[i + 1] / values[i]) ** u
        return out

    def breakpoints(self, t0, t1):
        times = np.array([p[0] for p in self.points])
        return times[(times > t0) & (times < t1)]


@dataclass(frozen=True, slots=True)
class Pulse(Profile):
    """Square pulse train: ``amplitude`` for ``duty`` (0..1] of each period.

    Pulses start at ``start + phase`` and repeat every ``period`` until ``stop``.
    """

    period: float
    duty: float
    amplitude: float
    phase: float = 0.0
    start: float = 0.0
    stop: float = math.inf

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period) and self.period >= MIN_PULSE_PERIOD_S):
            raise ParameterError(
                f"pulse period must be at least {MIN_PULSE_PERIOD_S * 1000:g} ms (a control "
                f"tick; shorter pulses would take the integrator forever), got {self.period!r} s"
            )
        if not 0 < self.duty <= 1:
            raise ParameterError(f"pulse duty must be in (0, 100] %, got {self.duty * 100:g} %")
        if not math.isfinite(self.amplitude):
            raise ParameterError(f"pulse amplitude must be finite, got {self.amplitude!r}")
        if not (math.isfinite(self.phase) and math.isfinite(self.start)):
            raise ParameterError("pulse phase and start must be finite")
        if self.stop <= self.start:
            raise ParameterError(
                f"pulse stop ({self.stop:g} s) must be after start ({self.start:g} s)"
            )

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        local = np.mod(t - self.start - self.phase, self.period)
        on = (local < self.duty * self.period) & (t >= self.start) & (t < self.stop)
        return np.where(on, self.amplitude, 0.0)

    def breakpoints(self, t0, t1):
        lo, hi = max(t0, self.start), min(t1, self.stop)
        if hi <= lo:
            return np.empty(0)
        origin = self.start + self.phase
        first = math.floor((lo - origin) / self.period)
        last = math.ceil((hi - origin) / self.period)
        k = np.arange(first, last + 1, dtype=float)
        edges = np.concatenate([origin + k * self.period, origin + (k + self.duty) * self.period])
        edges = np.concatenate([edges, [self.start, self.stop]])
        return np.unique(edges[(edges > t0) & (edges < t1) & np.isfinite(edges)])


@dataclass(frozen=True, slots=True)
class Sum(Profile):
    terms: tuple[Profile, ...]

    def __call__(self, t):
        if not self.terms:
            return np.zeros(np.shape(t))
        return np.sum([term(t) for term in self.terms], axis=0)

    def breakpoints(self, t0, t1):
        parts = [term.breakpoints(t0, t1) for term in self.terms]
        return np.unique(np.concatenate(parts)) if parts else np.empty(0)


ZERO = Constant(0.0)
