"""Units of the languages: every quantity is written with a unit (or takes the
SI default of its kind) and becomes an SI float here.

Tables are data: each kind lists its units and their factors to SI; samples
(``smp``) need the stroke's or controller's rate, beats (``b``) only make sense
in a score and are returned unconverted by :func:`time_or_beats`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from ..errors import ParameterError, SourceError
from ..limits import check_kind
from .ast import Quantity

DEG = math.pi / 180.0
TimeUnit = Literal["s", "b"]  # a time in seconds, or in quarter-note beats
Duration = tuple[TimeUnit, float]  # ("s", seconds) or ("b", beats)

# Alternative spellings → canonical unit.
_ALIASES = {
    "m/s^2": "m/s²",
    "m/s2": "m/s²",
    "rad/s^2": "rad/s²",
    "rad/s2": "rad/s²",
    "deg/s^2": "deg/s²",
    "deg/s2": "deg/s²",
    "°": "deg",
    "samples": "smp",
    "sec": "s",
    "beats": "b",
    "hz": "Hz",
    "khz": "kHz",
}


@dataclass(frozen=True, slots=True)
class Kind:
    """A physical kind: its units with factors to SI, and the unit assumed when none is written."""

    description: str
    factors: dict
    default: str


KINDS = {
    "length": Kind("a length", {"m": 1.0, "cm": 0.01, "mm": 0.001}, "m"),
    "mass": Kind("a mass", {"kg": 1.0, "g": 0.001}, "kg"),
    "angle": Kind("an angle", {"rad": 1.0, "deg": DEG}, "rad"),
    "speed": Kind("an angular speed", {"rad/s": 1.0, "deg/s": DEG}, "rad/s"),
    "angular_accel": Kind("an angular acceleration", {"rad/s²": 1.0, "deg/s²": DEG}, "rad/s²"),
    "accel": Kind("an acceleration", {"m/s²": 1.0}, "m/s²"),
    "time": Kind("a time", {"s": 1.0, "ms": 0.001, "smp": None}, "s"),
    "frequency": Kind("a frequency", {"Hz": 1.0, "kHz": 1000.0}, "Hz"),
    "fraction": Kind("a fraction", {"%": 0.01}, ""),
    "number": Kind("a plain number", {}, ""),
}


def canonical_unit(unit: str) -> str:
    return _ALIASES.get(unit, _ALIASES.get(unit.lower(), unit))


def _unit_list(kind: Kind) -> str:
    units = [u for u in kind.factors if u != kind.default] + (
        [kind.default] if kind.default else []
    )
    return ", ".join(units) if units else "no unit"


def convert(q: Quantity, kind: str, rate: float = 1000.0, what: str | None = None) -> float:
    """The SI value of ``q`` as a quantity of ``kind`` (samples at ``rate`` Hz), within
    the kind's bound (``limits.KIND_BOUNDS``): every quantity of a source passes here."""
    spec = KINDS[kind]
    unit = canonical_unit(q.unit) or spec.default
    if unit != spec.default and unit not in spec.factors:
        raise SourceError(
            f"expected {spec.description} ({_unit_list(spec)}), got {q.text!r}", q.span
        )
    factor = 1.0 if unit == spec.default else spec.factors[unit]
    value = q.value / rate if factor is None else q.value * factor
    return bounded(value, kind, q, what)


def bounded(value: float, kind: str, q: Quantity, what: str | None = None) -> float:
    try:
        return check_kind(value, kind, what or spec_name(kind))
    except ParameterError as error:
        raise SourceError(f"{error.message} ({q.text!r})", q.span) from None


def spec_name(kind: str) -> str:
    description = KINDS[kind].description if kind in KINDS else "a number of beats"
    return description[0].upper() + description[1:]


def convert_samples(q: Quantity, rate: float) -> int:
    """A length in samples: ``5000smp`` or a time (``5s``, ``454ms``) rounded to samples."""
    unit = canonical_unit(q.unit)
    if unit == "smp" or unit == "":
        bounded(q.value / rate, "time", q)
        if q.value != int(q.value):
            raise SourceError(f"a sample count must be a whole number, got {q.text!r}", q.span)
        return int(q.value)
    seconds = convert(q, "time", rate)
    return int(round(seconds * rate))


def time_or_beats(
    q: Quantity, rate: float = 1000.0, what: str | None = None
) -> tuple[TimeUnit, float]:
    """("b", beats) for ``2b``, else ("s", seconds) for s, ms, smp (bare numbers are seconds)."""
    if canonical_unit(q.unit) == "b":
        return "b", bounded(q.value, "beats", q, what)
    return "s", convert(q, "time", rate, what)


def integer(q: Quantity, what: str) -> int:
    if q.unit or not math.isfinite(q.value) or q.value != int(q.value):
        raise SourceError(f"{what} must be a whole number without unit, got {q.text!r}", q.span)
    return int(bounded(q.value, "number", q))
