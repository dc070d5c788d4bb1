"""Checks shared by every stroke model; messages name the parameter and its range."""

from __future__ import annotations

import math

from ..errors import ParameterError
from ..limits import MAX_LENGTH_SAMPLES, MAX_RATE
from .profiles import Profile


def finite(name: str, value) -> float:
    """``value`` as a float; anything but a finite int or float is a ParameterError."""
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def check_common(spec) -> None:
    """``length_samples`` and ``rate`` of any stroke spec."""
    n = spec.length_samples
    if isinstance(n, bool) or not isinstance(n, int) or not 2 <= n <= MAX_LENGTH_SAMPLES:
        raise ParameterError(
            f"length_samples must be an integer in [2, {MAX_LENGTH_SAMPLES}], got {n!r}"
        )
    rate = spec.rate
    if isinstance(rate, bool) or not isinstance(rate, int) or not 0 < rate <= MAX_RATE:
        raise ParameterError(f"rate must be an integer in [1, {MAX_RATE}] Hz, got {rate!r}")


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
