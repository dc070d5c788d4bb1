"""End of a stroke: the restoring sigmoid (thesis Figs. 21–22) and the preparation stroke.

Once gravity is "turned off", the stick follows a quintic (minimum-jerk
style) path from its state at the switch, (θs, ωs), to (target, 0) over
``duration`` seconds, with zero acceleration at both ends:

    θ(u) = θs + ωs·T·h1(u) + (target − θs)·h2(u),   u = (t − ts)/T ∈ [0, 1]
    h1 = u(1 − u)³(1 + 3u),  h2 = u³(10 − 15u + 6u²)

so position and velocity are continuous at the switch and at the end.  Since
h1 ≥ 0 and 0 ≤ h2 ≤ 1, a switch with ωs ≥ 0 never goes below
min(θs, target); a switch while falling may, which ``dips_below`` detects
exactly (roots of the derivative).

Gravity is off and the path starts with zero acceleration, so a stick that is
still rising at the switch coasts on and may overshoot: with v = ωs·T and
d = target − θs, θ'(u) = (1 − u)²·(v + 2vu + (30d − 15v)u²), so for ωs > 0 the
path stays at or below max(θs, target) exactly when v ≤ 2.5·d (it then rises
monotonically to the target), and a switch while falling never rises above
max(θs, target).  ``overshoot_margin`` is that test as a number that is >= 0
when the path does not overshoot.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.polynomial import Polynomial

from .spec import SigmoidStroke, StrokeResult

# The smoothstep h2 is the minimum-jerk move: its peak slope and curvature bound the
# speed and acceleration of a move of D rad in T s at D/T and D/T² times these.
MIN_JERK_PEAK_SPEED = 1.875  # max h2'(u), at u = 1/2
MIN_JERK_PEAK_ACCEL = 10 / math.sqrt(3)  # max |h2''(u)|, at u = 1/2 ± √3/6


def quintic(theta_s: float, omega_s: float, target: float, duration: float) -> Polynomial:
    """θ as a polynomial in u ∈ [0, 1] (see the module docstring)."""
    v, d = omega_s * duration, target - theta_s
    return Polynomial([theta_s, v, 0.0, -6 * v + 10 * d, 8 * v - 15 * d, -3 * v + 6 * d])


def smoothstep(u: np.ndarray) -> np.ndarray:
    """h2(u) = 10u³ − 15u⁴ + 6u⁵ on (n,) u ∈ [0, 1]: 0 → 1, zero slope and curvature at the ends."""
    return u**3 * (10 - 15 * u + 6 * u * u)


def dips_below(path: Polynomial, floor: float) -> bool:
    """Whether ``path`` goes below ``floor`` anywhere on u ∈ [0, 1] (beyond rounding)."""
    candidates = [0.0, 1.0]
    candidates += [r.real for r in path.deriv().roots() if abs(r.imag) < 1e-12 and 0 < r.real < 1]
    return min(path(np.array(candidates))) < floor - 1e-12


def overshoot_margin(theta, omega, target: float, duration):
    """>= 0 iff the quintic from (theta, omega) over ``duration`` stays <= max(theta, target).

    max(−ω, 2.5·(target − θ) − T·ω) (see the module docstring); works on floats
    and on equal-shape arrays.
    """
    return np.maximum(-omega, 2.5 * (target - theta) - duration * omega)


def fill_restore(
    angles: np.ndarray,
    times: np.ndarray,
    start: int,
    t_s: float,
    path: Polynomial,
    duration: float,
    target: float,
) -> None:
    """Write the restore path into ``angles[start:]`` (in place), then hold ``target``.

    angles, times: (n,) rad and s; ``start`` is the first sample after the switch.
    """
    u = (times[start:] - t_s) / duration
    # The path is flat to ~1e-27 rad within 1e-9 of its end: a sample that lands on
    # the end up to rounding gets the exact target.
    tail = np.where(u < 1.0 - 1e-9, path(np.clip(u, 0.0, 1.0)), target)
    angles[start:] = tail


def simulate_sigmoid(spec: SigmoidStroke) -> StrokeResult:
    """The preparation stroke: a smoothstep from ``start`` to ``end`` over all its samples."""
    n = spec.length_samples
    u = np.linspace(0.0, 1.0, n) if n > 1 else np.ones(1)
    angles = spec.start + (spec.end - spec.start) * smoothstep(u)
    return StrokeResult(
        angles=angles,
        impact_times=np.empty(0),
        impact_speeds=np.empty(0),
        grip=np.zeros(n),
        spec=spec,
        floor=-np.inf,
        rate=spec.rate,
        info={"model": "sigmoid"},
    )
