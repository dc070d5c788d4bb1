"""Checks shared by every stroke model; messages name the parameter and its range."""

from __future__ import annotations

from ..errors import ParameterError
from .profiles import Profile


def check_common(spec) -> None:
    """``length_samples`` and ``rate`` of any stroke spec."""
    n = spec.length_samples
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise ParameterError(f"length_samples must be an integer >= 2, got {n!r}")
    rate = spec.rate
    if isinstance(rate, bool) or not isinstance(rate, int) or rate <= 0:
        raise ParameterError(f"rate must be a positive integer (Hz), got {rate!r}")


def check_profiles(spec, *names: str) -> None:
    """Each named field must be a Profile (a bare number is a likely slip for Constant)."""
    for name in names:
        value = getattr(spec, name)
        if not isinstance(value, Profile):
            raise ParameterError(
                f"{name} must be a profile (Constant, Curve, Pulse or a sum), "
                f"got {type(value).__name__} {value!r}",
                hint="wrap a number as Constant(value)",
            )
