"""Stroke specifications (inputs of the engine) and stroke results (its outputs).

Specs are frozen and hashable: their ``repr`` plus the engine version keys the
disk cache.  Lengths are in samples at ``rate`` so a note's duration is known
without simulating it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .profiles import ZERO, Constant, Profile
from .stick import MINIBALL, SNARE, STANDARD_GRAVITY, Drum, Stick

DEFAULT_RATE = 1000  # Hz, the RDP's control rate


@dataclass(frozen=True, slots=True)
class Restore:
    """End of stroke: gravity off, a sigmoid back to ``target`` over ``duration`` s.

    The switch happens when the stick comes to rest on the head (neither
    ``at`` nor ``after_impacts`` given), at ``at`` seconds, or right after
    impact number ``after_impacts`` (or at rest, if that comes first); ``at``
    and ``after_impacts`` are exclusive.  The restore always ends by the
    stroke's last sample, never dips below the head and never overshoots
    above max(start, target) (a fast-rising stick flies on until it can be
    restored that way): the exact policy is in ``drumc.physics.bounce`` and
    docs/physics.md.
    """

    target: float = 0.0
    duration: float = 0.5
    at: float | None = None
    after_impacts: int | None = None


@dataclass(frozen=True, slots=True)
class BounceStroke:
    """The hybrid bounce model of thesis Chapter 4 (Eq. 15–17)."""

    stick: Stick = MINIBALL
    drum: Drum = SNARE
    theta0: float = 0.0  # rad
    omega0: float = 0.0  # rad/s
    grip: Profile = ZERO  # a_ext(t), m/s²
    gravity: Profile = Constant(STANDARD_GRAVITY)  # g(t), m/s²
    length_samples: int = 5000
    restore: Restore | None = Restore()
    rest_threshold: float = 0.05  # rad/s: rebounds slower than this end in resting contact
    rate: int = DEFAULT_RATE
    # The impact a note of this stroke lands on (1: the first); an ornament's main hit
    # (a flam's second).  Placement, not physics: it does not change the samples.
    main_hit: int = 1

    def __post_init__(self) -> None:
        # A drum the stick cannot reach is an error where the pair is put together.
        self.drum.theta_max(self.stick)


@dataclass(frozen=True, slots=True)
class OscillatorStroke:
    """Thesis Chapter 3: a PD controller read as m·y'' + d·y' + k·(y − r(t)) = 0.

    ``stiffness`` and ``damping`` are drawn over normalised time u ∈ [0, 1] and
    traversed in ``traversal`` seconds.  ``hits`` are (time s, amplitude)
    messages: each moves the reference r to its amplitude for ``hit_duration``
    s, pumping energy in.  ``constraint`` is an upper bound on y with
    restitution ``restitution`` (the drumhead; y is an angle in rad);
    ``constraint_side`` says whether it bounds y from above or below.
    """

    stiffness: Profile = Constant(400.0)
    damping: Profile = Constant(2.0)
    traversal: float = 1.0
    mass: float = 1.0
    equilibrium: float = 0.0
    y0: float = 0.0
    v0: float = 0.0
    hits: tuple[tuple[float, float], ...] = ()
    hit_duration: float = 0.02
    constraint: float | None = None
    restitution: float = 0.4
    length_samples: int = 5000
    rate: int = DEFAULT_RATE
    # "upper": y <= constraint (Fig. 11); "lower": y >= constraint, the drumhead
    # in the bounce model's angle convention (down is negative).
    constraint_side: str = "upper"
    rest_threshold: float = 0.05  # rad/s, as BounceStroke.rest_threshold


@dataclass(frozen=True, slots=True)
class SigmoidStroke:
    """A smooth preparation move from ``start`` to ``end`` rad (thesis 5.2.1)."""

    start: float = SNARE.theta_max(MINIBALL)  # the Table 1 drumhead angle, −0.26227 rad
    end: float = 0.0
    length_samples: int = 5000
    rate: int = DEFAULT_RATE


StrokeSpec = BounceStroke | OscillatorStroke | SigmoidStroke


@dataclass(frozen=True, eq=False)
class StrokeResult:
    """A simulated stroke.

    angles: (n,) rad, the continuous solution sampled at ``rate`` Hz (t = i/rate).
    impact_times: (k,) s, increasing, located between samples.
    impact_speeds: (k,) rad/s, positive magnitudes of ω just before impact.
    grip: (n,) m/s², a_ext sampled like ``angles`` (zeros where not applicable).
    floor: rad, the drumhead angle no sample may go below (−inf if none).
    """

    angles: np.ndarray
    impact_times: np.ndarray
    impact_speeds: np.ndarray
    grip: np.ndarray
    spec: StrokeSpec
    floor: float
    rate: int = DEFAULT_RATE
    info: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return len(self.angles) / self.rate
