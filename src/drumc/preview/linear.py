"""The loop of ``drumc.preview.loop`` with its nonlinear parts removed, as matrices.

Without saturation, contact, quantization, Coulomb friction and gravity the
per-tick loop is a linear recurrence x[k+1] = A·x[k] + B·r[k], θ[k] = C·x[k],
written here with the very coefficients the loop uses.  Its poles say whether
a set of gains is stable; tests check the loop against scipy's simulation of
an independently built model.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError, Span
from .loop import Arm, _constants
from .plant import Plant

# A pole this close to the unit circle is treated as unstable (rounding).
STABILITY_MARGIN = 1e-9


def closed_loop(plant: Plant, arm: Arm, kp: float, ki: float, kd: float):
    """(A, B, C, D) of the linear loop, state [θ, θ', ∫, ė_f, e_prev, pending…].

    The integral state is left out when ki = 0 (it would be a constant).
    """
    k = _constants(plant, arm)
    dt = k["dt"]
    decay, k_tw, k_tf, k_wf = k["step"]
    keep, gain_d = k["filter"] / (k["filter"] + dt), 1.0 / (k["filter"] + dt)
    d = plant.delay_ticks
    n = 5 + d
    A, B = np.zeros((n, n)), np.zeros((n, 1))
    # e = r − θ; each row below is the loop's update of one state.
    e = np.zeros(n + 1)  # coefficients over [state…, r]
    e[0], e[n] = -1.0, 1.0
    rows = {
        3: keep * _unit(n + 1, 3) + gain_d * (e - _unit(n + 1, 4)),  # filtered derivative
        4: e,  # last error
        2: _unit(n + 1, 2) + ki * dt * e,  # integral (as a torque)
    }
    u = kp * e + rows[2] + kd * rows[3]
    tau = _unit(n + 1, 5) if d else u
    for j in range(d - 1):
        rows[5 + j] = _unit(n + 1, 6 + j)
    if d:
        rows[4 + d] = u
    rows[0] = _unit(n + 1, 0) + k_tw * _unit(n + 1, 1) + k_tf * tau
    rows[1] = decay * _unit(n + 1, 1) + k_wf * tau
    for i, row in rows.items():
        A[i], B[i] = row[:n], row[n]
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    keep_states = [i for i in range(n) if i != 2 or ki != 0]
    A = A[np.ix_(keep_states, keep_states)]
    return A, B[keep_states], C[:, keep_states], np.zeros((1, 1))


def _unit(n: int, i: int) -> np.ndarray:
    v = np.zeros(n)
    v[i] = 1.0
    return v


def largest_pole(plant: Plant, arm: Arm, kp: float, ki: float, kd: float) -> float:
    """max |z| over the linear loop's poles (< 1: stable)."""
    A = closed_loop(plant, arm, kp, ki, kd)[0]
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def is_stable(plant: Plant, arm: Arm, kp: float, ki: float, kd: float) -> bool:
    return largest_pole(plant, arm, kp, ki, kd) < 1.0 - STABILITY_MARGIN


def require_stable(
    plant: Plant, arm: Arm, kp: float, ki: float, kd: float, where: str, span: Span | None = None
) -> None:
    """Raise a ParameterError naming ``where`` (e.g. the plant's [pid] fields) if unstable."""
    pole = largest_pole(plant, arm, kp, ki, kd)
    if pole >= 1.0 - STABILITY_MARGIN:
        raise ParameterError(
            f"{where}: the gains kp={kp:g}, ki={ki:g}, kd={kd:g} make the closed loop unstable "
            f"(a pole of the linearised loop at |z| = {pole:.4f}, must be < 1; inertia "
            f"{arm.inertia:.3g} kg·m², {plant.rate:g} Hz, delay {plant.delay_ticks} tick(s))",
            span,
            hint="lower kp or ki; kd damps the loop, but with its delay too much kd rings too",
        )
