"""The arm's controller block: what every stage from resolve to render agrees on.

Declared in an orchestra (``controller NAME rate=... counts_per_rad=...``),
chosen by the score, carried by the placed ``Program`` and the compiled
``MotorStream``, read by safety and by every renderer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Controller:
    """The arm's controller block: sample rate, encoder scaling and limits.

    command = zero + direction · angle · counts_per_rad  (rounded if integer).
    Joint limits ``min_angle``/``max_angle`` in rad; ``max_speed`` rad/s;
    ``max_accel`` rad/s² (away from impacts; at an impact only the part of
    the reversal the drumhead supplies, −c·ω, is exempt: see ``drumc.safety``).
    """

    rate: int = 1000
    counts_per_rad: float = 4096 / (2 * math.pi)
    zero: float = 2048.0
    direction: int = 1
    integer: bool = True
    min_angle: float = -0.2623
    max_angle: float = 1.2
    max_speed: float = 60.0
    max_accel: float = 5000.0
    name: str = "rdp"
    plant: str | None = None  # the arm's plant file (drumc.preview), as the orchestra names it
