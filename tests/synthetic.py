"""Hand-built stroke results with exact, analytic trajectories (no engine needed).

``bounce`` is a point falling under a constant angular acceleration onto a
floor with restitution c: parabolic flights between exactly known impacts.
"""

from __future__ import annotations

import math

import numpy as np

from drumc.physics.spec import BounceStroke, SigmoidStroke, StrokeResult
from drumc.physics.stick import SNARE, Drum

FLOOR = -0.26


def bounce_path(t, top=0.3, g=40.0, c=0.6, floor=FLOOR, rest_speed=0.05):
    """Angles (len(t),) and the impact times and speeds of an analytic bounce."""
    t = np.asarray(t, dtype=float)
    out = np.full(t.shape, floor)
    times, speeds = [], []
    t0, y0, v0 = 0.0, top, 0.0
    while True:
        s = (v0 + math.sqrt(v0 * v0 + 2 * g * (y0 - floor))) / g
        inside = (t >= t0) & (t < t0 + s)
        u = t[inside] - t0
        out[inside] = y0 + v0 * u - g * u * u / 2
        speed = g * s - v0
        if t0 + s > t[-1]:
            break
        times.append(t0 + s)
        speeds.append(speed)
        if c * speed < rest_speed:
            break
        t0, y0, v0 = t0 + s, floor, c * speed
    return out, np.array(times), np.array(speeds)


def bounce(n=1000, rate=1000, top=0.3, g=40.0, c=0.6, floor=FLOOR) -> StrokeResult:
    angles, times, speeds = bounce_path(np.arange(n) / rate, top, g, c, floor)
    spec = BounceStroke(drum=Drum(SNARE.height, c), theta0=top, length_samples=n, rate=rate)
    return StrokeResult(angles, times, speeds, np.zeros(n), spec, floor, rate)


def ramp(start, end, n=500, rate=1000) -> StrokeResult:
    """A stroke with no impacts and no floor: a straight line start → end."""
    angles = np.linspace(start, end, n)
    spec = SigmoidStroke(start=start, end=end, length_samples=n, rate=rate)
    return StrokeResult(angles, np.empty(0), np.empty(0), np.zeros(n), spec, -math.inf, rate)
