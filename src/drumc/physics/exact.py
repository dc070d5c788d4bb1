"""Closed-form reference for a bounce stroke under constant forcing.

With constant g and a_ext, Eq. 15 reads θ'' = −A cos θ, A = α g + β a_ext,
whose first integral ω²/2 + A sin θ = E is conserved in flight.  Every impact
speed then follows in closed form (each rebound keeps c of the speed and the
flight returns at the same speed), and every flight time is a quadrature of
dt = dθ / √(2(E − A sin θ)).  Independent of the integrator: tests and
``bench/physics.py`` measure the engine against it.
"""

from __future__ import annotations

import math

import numpy as np


def _transit(A: float, E: float, lo: float, hi: float) -> float:
    """Time to travel between angles lo < hi at energy E (hi may be the apex).

    Substituting θ = hi − s² removes the inverse-square-root singularity at an
    apex; sin hi − sin θ is written as a product to avoid cancellation.
    """
    k = E - A * math.sin(hi)

    def integrand(s: float) -> float:
        drop = 2.0 * A * math.cos(hi - 0.5 * s * s) * math.sin(0.5 * s * s)
        return 2.0 * s / math.sqrt(2.0 * (k + drop))

    from scipy.integrate import quad  # here: importing the module loads no scipy

    value, _ = quad(integrand, 0.0, math.sqrt(hi - lo), epsabs=1e-15, epsrel=1e-13, limit=200)
    return value


transit = _transit  # public: drumc.fit.design builds flights from it


def exact_impacts(
    A: float, theta0: float, omega0: float, floor: float, c: float, count: int
) -> tuple[np.ndarray, np.ndarray]:
    """The first ``count`` impact times (s) and speeds (rad/s), shapes (count,).

    Requires A > 0 and flights that stay below θ = π/2 (no swing over the top).
    """
    energy = 0.5 * omega0 * omega0 + A * math.sin(theta0)
    speed = math.sqrt(2.0 * (energy - A * math.sin(floor)))
    if omega0 > 0:
        apex = math.asin(energy / A)
        t = _transit(A, energy, theta0, apex) + _transit(A, energy, floor, apex)
    else:
        t = _transit(A, energy, floor, theta0)
    times, speeds = [t], [speed]
    for _ in range(count - 1):
        rebound = c * speeds[-1]
        energy = 0.5 * rebound * rebound + A * math.sin(floor)
        apex = math.asin(energy / A)
        times.append(times[-1] + 2.0 * _transit(A, energy, floor, apex))
        speeds.append(rebound)
    return np.array(times), np.array(speeds)
