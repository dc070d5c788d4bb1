"""Fast scalar evaluation of profiles inside the integrator's right-hand side.

``Profile.__call__`` works on arrays, which costs microseconds per call; the
ODE right-hand side calls a profile a dozen times per step, so profiles are
compiled once into plain-float closures here.  Inside one integration segment
(between two breakpoints) the time is clamped a hair inside the segment, so a
stage evaluated exactly on a breakpoint sees the value of its own segment and
never the one after a jump.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable

from .profiles import Constant, Curve, Profile, Pulse, Sum

ScalarFn = Callable[[float], float]

# Clamp margin inside a segment (s).  Far below the 1 µs impact tolerance, far
# above the rounding error of breakpoint times of a few seconds.
EDGE = 1e-10


def compile_profile(profile: Profile) -> ScalarFn:
    """A ``float -> float`` closure equal to ``profile.at`` (unknown types fall back to it)."""
    if isinstance(profile, Constant):
        value = float(profile.value)
        return lambda t: value
    if isinstance(profile, Curve):
        return _compile_curve(profile)
    if isinstance(profile, Pulse):
        return _compile_pulse(profile)
    if isinstance(profile, Sum):
        parts = [compile_profile(term) for term in profile.terms]
        return lambda t: math.fsum(part(t) for part in parts)
    return profile.at


def _compile_curve(curve: Curve) -> ScalarFn:
    times = [float(p[0]) for p in curve.points]
    values = [float(p[1]) for p in curve.points]
    shapes = curve.shapes

    def fn(t: float) -> float:
        if t <= times[0]:
            return values[0]
        if t >= times[-1]:
            return values[-1]
        i = bisect_right(times, t) - 1
        u = (t - times[i]) / (times[i + 1] - times[i])
        shape = shapes[i]
        if shape == "step":
            return values[i]
        if shape == "exp":
            return values[i] * (values[i + 1] / values[i]) ** u
        return values[i] + u * (values[i + 1] - values[i])

    return fn


def _compile_pulse(pulse: Pulse) -> ScalarFn:
    period, start, stop = pulse.period, pulse.start, pulse.stop
    origin, width, amplitude = pulse.start + pulse.phase, pulse.duty * pulse.period, pulse.amplitude

    def fn(t: float) -> float:
        if t < start or t >= stop:
            return 0.0
        return amplitude if (t - origin) % period < width else 0.0

    return fn


def clamped(fn: ScalarFn, lo: float, hi: float) -> ScalarFn:
    """``fn`` seen from inside the segment [lo, hi]: times clamped EDGE inside it."""
    if hi - lo <= 2 * EDGE:
        mid = 0.5 * (lo + hi)
        return lambda t: fn(mid)
    lo_in, hi_in = lo + EDGE, hi - EDGE
    return lambda t: fn(min(max(t, lo_in), hi_in))


def constant_on(profile: Profile, lo: float, hi: float) -> float | None:
    """The profile's value if it is constant on the open segment (lo, hi), else None.

    (lo, hi) must not contain a breakpoint of ``profile``; then a pulse is
    constant and so is a step segment of a curve.  The ODE right-hand side
    uses this to skip profile evaluation altogether, the common case.
    """
    mid = 0.5 * (lo + hi)
    if isinstance(profile, (Constant, Pulse)):
        return profile.at(mid)
    if isinstance(profile, Curve):
        times = [p[0] for p in profile.points]
        if mid <= times[0] or mid >= times[-1]:
            return profile.at(mid)
        i = bisect_right(times, mid) - 1
        same = profile.points[i][1] == profile.points[i + 1][1]
        return profile.at(mid) if profile.shapes[i] == "step" or same else None
    if isinstance(profile, Sum):
        parts = [constant_on(term, lo, hi) for term in profile.terms]
        known = [p for p in parts if p is not None]
        return math.fsum(known) if len(known) == len(parts) else None
    return None


def segment_edges(profiles: list[Profile], t0: float, t1: float, scale: float = 1.0) -> list[float]:
    """Sorted times in (t0, t1) where any profile (time-scaled by ``scale``) jumps or bends."""
    edges: set[float] = set()
    for profile in profiles:
        for b in profile.breakpoints(t0 / scale, t1 / scale):
            edges.add(float(b) * scale)
    return sorted(e for e in edges if t0 < e < t1)
