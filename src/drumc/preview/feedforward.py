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
    padded = np.concatenate([[r[0]], r, [r[-1], r[-1]]])  # at rest beyond both ends
    omega, alpha, theta = _terms(padded, rate)
    alpha = _bridge_impacts(alpha, impact_times, rate)
    return _torque(plant, arm, omega, alpha, theta)


def _terms(padded: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ω, α and θ of ticks k .. k + m − 1 from the angles of samples k − 1 .. k + m + 1 (m + 3,)."""
    dt = 1.0 / rate
    step = np.diff(padded) / dt  # (m + 2,): speed over each interval
    omega = step[1:-1]  # over [k, k+1]
    alpha = (step[2:] - step[:-2]) / (2 * dt)  # mean of the central differences at k, k+1
    theta = (padded[1:-2] + padded[2:-1]) / 2
    return omega, alpha, theta


def _torque(plant: Plant, arm: Arm, omega, alpha, theta) -> np.ndarray:
    torque = arm.inertia * alpha + plant.viscous * omega
    if plant.coulomb_friction:
        torque += plant.coulomb * np.clip(omega / COULOMB_SMOOTHING, -1.0, 1.0)
    if plant.gravity:
        torque += arm.gravity_torque * np.cos(theta)
    return torque


def _masked_ticks(impact_times: np.ndarray, rate: float, n: int) -> np.ndarray:
    """The ticks (sorted, unique) whose α stencil holds an impact."""
    j = np.floor(np.asarray(impact_times, dtype=float) * rate).astype(int)
    k = np.concatenate([j - 1, j, j + 1])
    return np.unique(k[(k >= 0) & (k < n)])


def _bridge_impacts(alpha: np.ndarray, impact_times: np.ndarray, rate: float) -> np.ndarray:
    """``alpha`` with every tick whose stencil holds an impact interpolated from its neighbours."""
    n = len(alpha)
    if len(impact_times) == 0:
        return alpha
    masked = np.zeros(n, dtype=bool)
    masked[_masked_ticks(impact_times, rate, n)] = True
    return _bridged(alpha, masked, np.arange(n))


def _bridged(alpha: np.ndarray, masked: np.ndarray, ticks: np.ndarray) -> np.ndarray:
    if masked.all():
        return np.zeros(len(alpha))
    bridged = alpha.copy()
    bridged[masked] = np.interp(ticks[masked], ticks[~masked], alpha[~masked])
    return bridged


class TorqueWindows:
    """``feedforward_torque`` of any stretch of ticks, read from the stream's blocks.

    ``window(lo, hi)`` gives exactly ``feedforward_torque(stream, ...)[lo:hi]``:
    the angles are read one sample beyond each end (the stream held at rest
    beyond its own ends), and a bridged α reaches out to the nearest ticks
    whose stencils hold no impact, wherever they are.  Only the masked ticks
    (three per impact) are held, never the whole stream.
    """

    def __init__(self, stream: MotorStream, plant: Plant, stick: Stick = MINIBALL):
        self.stream, self.plant = stream, plant
        self.arm = arm_for(plant, stick, stream.head, 1.0)
        self.n = stream.length
        self.masked = _masked_ticks(stream.onsets.times, stream.rate, self.n)
        # Runs of consecutive masked ticks: masked[first[i]] .. masked[last[i]].
        breaks = np.flatnonzero(np.diff(self.masked) != 1)
        self.first = np.concatenate([[0], breaks + 1])
        self.last = np.concatenate([breaks, [len(self.masked) - 1]])

    def _run(self, tick: int) -> int | None:
        """The run of masked ticks holding ``tick``, or None if it is not masked."""
        i = int(np.searchsorted(self.masked, tick))
        if i == len(self.masked) or self.masked[i] != tick:
            return None
        return int(np.searchsorted(self.last, i))

    def _span(self, lo: int, hi: int) -> tuple[int, int]:
        """Ticks a ≤ lo, b ≥ hi − 1 whose α bridges lo .. hi − 1 as in the whole stream."""
        a, b = lo - 1, hi
        run = self._run(a)
        if run is not None:
            a = int(self.masked[self.first[run]]) - 1
        run = self._run(b)
        if run is not None:
            b = int(self.masked[self.last[run]]) + 1
        return max(a, 0), min(b, self.n - 1)

    def __call__(self, lo: int, hi: int) -> np.ndarray:
        lo, hi = max(lo, 0), min(hi, self.n)
        if self.n < 2 or hi <= lo:
            return np.zeros(max(hi - lo, 0))
        a, b = self._span(lo, hi)
        ticks = np.arange(a - 1, b + 3)
        angles = self.stream.samples.take(np.clip(ticks, 0, self.n - 1))
        omega, alpha, theta = _terms(angles, self.stream.rate)
        if len(self.masked):
            inside = self.masked[
                np.searchsorted(self.masked, a) : np.searchsorted(self.masked, b + 1)
            ]
            masked = np.zeros(b - a + 1, dtype=bool)
            masked[inside - a] = True
            alpha = _bridged(alpha, masked, np.arange(a, b + 1))
        keep = slice(lo - a, hi - a)
        return _torque(self.plant, self.arm, omega[keep], alpha[keep], theta[keep])
