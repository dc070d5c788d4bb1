"""Checks shared by every stroke model; messages name the parameter and its range."""

from __future__ import annotations

from ..errors import ParameterError


def check_common(spec) -> None:
    """``length_samples`` and ``rate`` of any stroke spec."""
    n = spec.length_samples
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise ParameterError(f"length_samples must be an integer >= 2, got {n!r}")
    rate = spec.rate
    if isinstance(rate, bool) or not isinstance(rate, int) or rate <= 0:
        raise ParameterError(f"rate must be a positive integer (Hz), got {rate!r}")
