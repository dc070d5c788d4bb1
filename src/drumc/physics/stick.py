"""Stick and drum geometry (thesis Eq. 11, 15, 16) with validated parameters.

Angles: θ = 0 is parallel to the drumhead, down is negative.  The equation of
motion is written as θ'' = −cos θ · (α·g(t) + β·a_ext(t)) with the gains
α = 3k / D and β = 3k' / D, D = 3x² − 3xL + L² (Eq. 15).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ParameterError
from .validate import finite

STANDARD_GRAVITY = 9.8  # m/s², the thesis's value


def _positive(name: str, value: float, unit: str) -> float:
    value = finite(name, value)
    if value <= 0:
        raise ParameterError(f"{name} must be > 0 {unit}, got {value:g} {unit}")
    return value


@dataclass(frozen=True, slots=True)
class Stick:
    """A uniform rod pivoted at ``pivot`` metres from its tip.

    length: L (m); pivot: x, fulcrum distance from the tip (m), 0 < x < L;
    com: k, centre of mass distance from the pivot (m); thumb: k', thumb
    contact distance from the pivot (m); mass: m (kg).
    ``printed_gains`` replaces the geometric (α, β) by fixed values; it exists
    only for the preset that reproduces the thesis's printed Eq. 18.
    """

    length: float
    pivot: float
    com: float
    thumb: float
    mass: float
    printed_gains: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        length = _positive("stick length", self.length, "m")
        pivot = _positive("stick pivot (distance from the tip)", self.pivot, "m")
        if pivot >= length:
            raise ParameterError(
                f"stick pivot must lie on the stick: 0 < pivot < length = {length:g} m, "
                f"got {pivot:g} m"
            )
        # Both lie on the rod: at most the longer of its two arms from the pivot.
        reach = max(pivot, length - pivot)
        for name, value in (("com", self.com), ("thumb", self.thumb)):
            value = finite(f"stick {name} (distance from the pivot)", value)
            if not 0 <= value <= reach:
                raise ParameterError(
                    f"stick {name} must lie on the stick: 0 <= {name} <= {reach:g} m (the "
                    f"longer arm of a {length:g} m stick pivoted {pivot:g} m from its tip), "
                    f"got {value:g} m"
                )
        _positive("stick mass", self.mass, "kg")

    @property
    def inertia(self) -> float:
        """Moment of inertia about the pivot, I = m/3 · (3x² − 3xL + L²) (Eq. 11), kg·m²."""
        return self.mass / 3.0 * self._shape()

    def _shape(self) -> float:
        x, L = self.pivot, self.length
        return 3 * x * x - 3 * x * L + L * L

    @property
    def gains(self) -> tuple[float, float]:
        """(α, β) of θ'' = −cos θ (α g + β a_ext): α in 1/m, β in 1/m."""
        if self.printed_gains is not None:
            return self.printed_gains
        shape = self._shape()
        return 3.0 * self.com / shape, 3.0 * self.thumb / shape


@dataclass(frozen=True, slots=True)
class Drum:
    """A drumhead ``height`` metres below the pivot, with restitution c in (0, 1]."""

    height: float
    restitution: float = 0.86

    def __post_init__(self) -> None:
        _positive("drum height (pivot above the head)", self.height, "m")
        c = finite("restitution", self.restitution)
        if c < 0:
            raise ParameterError(
                f"restitution must be in (0, 1], got {c:g}: drumc takes the magnitude c "
                f"(the rebound is ω_after = −c·ω_before), so the thesis's −0.86 is written "
                f"{-c:g}"
            )
        if not 0 < c <= 1:
            raise ParameterError(f"restitution must be in (0, 1], got {c:g}")

    def theta_max(self, stick: Stick) -> float:
        """Drumhead contact angle θ_max = −asin(h/x) (Eq. 16), rad."""
        if self.height >= stick.pivot:
            raise ParameterError(
                f"drum height must be below the pivot distance: 0 < height < pivot = "
                f"{stick.pivot:g} m, got {self.height:g} m (the stick could never reach the head)"
            )
        return -math.asin(self.height / stick.pivot)


# Table 1: Zildjian Maple Mini-ball.
MINIBALL = Stick(length=0.39, pivot=0.27, com=0.075, thumb=0.01, mass=0.0373)
SNARE = Drum(height=0.07, restitution=0.86)

# The thesis's printed Eq. 18, θ'' = −cos θ (0.735 + 0.001 a)/0.0714, which does
# not follow from Eq. 15 with Table 1 (that gives (0.735 + 0.01 a)/0.0183).
# Offered only to reproduce the thesis's figures.
MINIBALL_EQ18_PRINTED = Stick(
    length=0.39,
    pivot=0.27,
    com=0.075,
    thumb=0.01,
    mass=0.0373,
    printed_gains=(0.735 / STANDARD_GRAVITY / 0.0714, 0.001 / 0.0714),
)

STICK_PRESETS = {"miniball": MINIBALL, "miniball_eq18_printed": MINIBALL_EQ18_PRINTED}
DRUM_PRESETS = {"snare": SNARE}
