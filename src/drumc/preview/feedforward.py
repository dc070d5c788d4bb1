"""Feedforward: the torque the stream itself asks of the motor, tick by tick.

τ_ff = J·α + b·ω + τc·sign(ω) + m·g·k·cos θ, from the reference alone:
inertia, friction, and holding the stick against gravity.  α, ω and θ are
taken at the middle of each tick (the torque is held over the tick), and the
kinks at impacts are masked: there the drumhead, not the motor, reverses the
stick, so α is bridged across them from its values on either side.
"""

from __future__ import annotations

import numpy as np

from ..physics.stick import MINIBALL, Stick
from ..stream import MotorStream
from .loop import Arm, arm_for
from .plant import Plant

# Below this speed (rad/s) the Coulomb term fades in linearly instead of
# switching sign, so a stick held still gets no chattering ±τc.
COULOMB_SMOOTHING = 0.01


def feedforward_torque(stream: MotorStream, plant: Plant, stick: Stick = MINIBALL) -> np.ndarray:
    """(n,) N·m at the stick: the torque to deliver over each tick of ``stream``.

    ``stick`` defaults to the thesis's Mini-ball, the stick of ``orchestra/rdp.orc``
    (``drumc.preview.run.stick_of`` finds a compiled program's).
    """
    arm = arm_for(plant, stick, stream.head, 1.0)
    impacts = np.array([o.time for o in stream.onsets], dtype=float)
    return reference_torque(stream.angles, stream.rate, plant, arm, impacts)


def reference_torque(
    angles: np.ndarray, rate: float, plant: Plant, arm: Arm, impact_times: np.ndarray
) -> np.ndarray:
    """(n,) N·m for ``angles`` (n,) rad at ``rate`` Hz with impacts at ``impact_times`` s."""
    r = np.asarray(angles, dtype=float)
    n = len(r)
    if n < 2:
        return np.zeros(n)
    dt = 1.0 / rate
    padded = np.concatenate([[r[0]], r, [r[-1], r[-1]]])  # at rest beyond both ends
    step = np.diff(padded) / dt  # (n + 2,): speed over each interval
    omega = step[1:-1]  # over [k, k+1]
    alpha = (step[2:] - step[:-2]) / (2 * dt)  # mean of the central differences at k, k+1
    alpha = _bridge_impacts(alpha, impact_times, rate)
    theta = (padded[1:-2] + padded[2:-1]) / 2
    torque = arm.inertia * alpha + plant.viscous * omega
    if plant.coulomb_friction:
        torque += plant.coulomb * np.clip(omega / COULOMB_SMOOTHING, -1.0, 1.0)
    if plant.gravity:
        torque += arm.gravity_torque * np.cos(theta)
    return torque


def _bridge_impacts(alpha: np.ndarray, impact_times: np.ndarray, rate: float) -> np.ndarray:
    """``alpha`` with every tick whose stencil holds an impact interpolated from its neighbours."""
    n = len(alpha)
    if len(impact_times) == 0:
        return alpha
    j = np.floor(np.asarray(impact_times) * rate).astype(int)
    masked = np.zeros(n, dtype=bool)
    for offset in (-1, 0, 1):
        k = j + offset
        masked[k[(k >= 0) & (k < n)]] = True
    if masked.all():
        return np.zeros(n)
    ticks = np.arange(n)
    bridged = alpha.copy()
    bridged[masked] = np.interp(ticks[masked], ticks[~masked], alpha[~masked])
    return bridged
