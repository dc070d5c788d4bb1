"""The arm as a plant: motor, belt, inertia, friction, encoder, loop rate and PID.

A plant is a TOML file (``orchestra/rdp.plant.toml`` is the RDP's) read by
``load_plant(path)``.  Every physical field is required, is a number in SI
units with the unit in its key, and is checked against the range in
``FIELDS``; all problems of a file are reported together, each naming its
``[section] key`` and, where the key is found in the text, its line.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass, replace
from pathlib import Path

from ..errors import DrumcError, ParameterError, Span, did_you_mean, raise_collected
from ..resources import data_dir
from ..sources import parse_table, read_text

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover - exercised on Python 3.10 only
    pass

FORMAT = 1
DEFAULT_PLANT = "rdp.plant.toml"


@dataclass(frozen=True, slots=True)
class Field:
    """One numeric plant field: ``[section] key``, valid in (low, high] or [low, high]."""

    section: str
    key: str
    attr: str
    low: float
    high: float
    low_open: bool
    meaning: str
    integer: bool = False

    def check(self, value) -> str | None:
        """A message saying why ``value`` is not valid, or None."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"must be a number, got {value!r}"
        if not math.isfinite(value):
            return f"must be finite, got {value}"
        if self.integer and value != int(value):
            return f"must be a whole number, got {value:g}"
        below = value <= self.low if self.low_open else value < self.low
        if below or value > self.high:
            bracket = "(" if self.low_open else "["
            return (
                f"must be in {bracket}{self.low:g}, {self.high:g}] ({self.meaning}), got {value:g}"
            )
        return None


# (section, key, Plant attribute, low, high, low excluded, meaning)
FIELDS = tuple(
    Field(*row)
    for row in (
        ("motor", "torque_constant_nm_per_a", "torque_constant", 0, 10, True, "N·m/A"),
        ("motor", "torque_limit_nm", "torque_limit", 0, 100, True, "the motor's peak N·m"),
        ("motor", "rotor_inertia_kg_m2", "rotor_inertia", 0, 1, False, "kg·m² at the motor"),
        ("drive", "gear_ratio", "gear_ratio", 0, 1000, True, "motor turns per stick turn"),
        ("drive", "efficiency", "efficiency", 0, 1, True, "share of motor torque delivered"),
        ("load", "mount_inertia_kg_m2", "mount_inertia", 0, 1, False, "kg·m² at the stick"),
        ("load", "viscous_friction_nm_s_per_rad", "viscous", 0, 100, False, "N·m·s/rad"),
        ("load", "coulomb_friction_nm", "coulomb", 0, 100, False, "N·m at the stick"),
        ("loop", "rate_hz", "rate", 0, 1e7, True, "Hz"),
        ("loop", "delay_s", "delay", 0, 0.1, False, "s from command to torque"),
        ("pid", "kp_nm_per_rad", "kp", 0, 1e6, False, "N·m/rad"),
        ("pid", "ki_nm_per_rad_s", "ki", 0, 1e8, False, "N·m/(rad·s)"),
        ("pid", "kd_nm_s_per_rad", "kd", 0, 1e4, False, "N·m·s/rad"),
        ("pid", "derivative_filter_s", "derivative_filter", 0, 1, False, "s"),
    )
) + (
    Field("sensor", "encoder_counts_per_rev", "counts_per_rev", 0, 2**32, True,
          "counts per motor revolution", integer=True),
)  # fmt: skip
SWITCHES = {"feedforward": ("pid", False)} | {
    name: ("model", True)
    for name in ("saturation", "contact", "quantization", "coulomb_friction", "gravity")
}
TOP_KEYS = {"format", "name"}


@dataclass(frozen=True, slots=True)
class Plant:
    """The arm between the controller's command and the stick (SI units).

    Torques, inertias, friction and gains are at the stick's axis except
    ``torque_limit`` and ``rotor_inertia``, which are at the motor;
    ``counts_per_rev`` counts one motor revolution.  The switches
    ``saturation`` … ``gravity`` turn parts of the model off, for checks.
    """

    name: str
    torque_constant: float
    torque_limit: float
    rotor_inertia: float
    gear_ratio: float
    efficiency: float
    mount_inertia: float
    viscous: float
    coulomb: float
    counts_per_rev: int
    rate: float
    delay: float
    kp: float
    ki: float
    kd: float
    derivative_filter: float
    feedforward: bool = False
    saturation: bool = True
    contact: bool = True
    quantization: bool = True
    coulomb_friction: bool = True
    gravity: bool = True
    source: str | None = None

    @property
    def stick_torque_limit(self) -> float:
        """The largest torque the motor delivers to the stick, N·m."""
        return self.torque_limit * self.gear_ratio * self.efficiency

    @property
    def reflected_inertia(self) -> float:
        """Rotor and mount inertia about the stick's axis (without the stick), kg·m²."""
        return self.rotor_inertia * self.gear_ratio**2 + self.mount_inertia

    @property
    def resolution(self) -> float:
        """One encoder count at the stick, rad."""
        return 2 * math.pi / (self.counts_per_rev * self.gear_ratio)

    @property
    def delay_ticks(self) -> int:
        return round(self.delay * self.rate)

    def current(self, stick_torque: float) -> float:
        """The motor current that delivers ``stick_torque`` N·m to the stick, A."""
        return stick_torque / (self.gear_ratio * self.efficiency * self.torque_constant)

    def with_gains(self, kp: float, ki: float, kd: float) -> Plant:
        return replace(self, kp=kp, ki=ki, kd=kd)


def default_plant_path() -> Path:
    return data_dir("orchestra") / DEFAULT_PLANT


def default_plant() -> Plant:
    """The shipped RDP plant (``orchestra/rdp.plant.toml``)."""
    return load_plant(default_plant_path())


def load_plant(path: str | Path) -> Plant:
    """Read and check a plant file; every problem is reported, naming its field."""
    path = str(path)
    text = read_text(path, "plant")
    data = parse_table(text, path, "plant file")
    errors: list[DrumcError] = []

    def fail(
        message: str, section: str | None = None, key: str | None = None, hint: str | None = None
    ) -> None:
        errors.append(ParameterError(message, _locate(text, path, section, key), hint))

    values = _fields(data, fail) | _switches(data, fail)
    _check_top(data, path, fail)
    raise_collected(errors)
    delay_ticks = values["delay"] * values["rate"]
    if abs(delay_ticks - round(delay_ticks)) > 1e-6:
        raise ParameterError(
            f"[loop] delay_s must be a whole number of loop ticks (1/rate_hz = "
            f"{1 / values['rate']:g} s), got {values['delay']:g} s",
            _locate(text, path, "loop", "delay_s"),
        )
    name = data.get("name", Path(path).name.split(".")[0])
    return Plant(name=str(name), source=path, **values)


def _fields(data: dict, fail) -> dict:
    values = {}
    for field in FIELDS:
        section = data.get(field.section)
        if not isinstance(section, dict) or field.key not in section:
            fail(f"missing [{field.section}] {field.key} ({field.meaning})")
            continue
        problem = field.check(section[field.key])
        if problem:
            fail(f"[{field.section}] {field.key} {problem}", field.section, field.key)
        else:
            value = section[field.key]
            values[field.attr] = int(value) if field.integer else float(value)
    return values


def _switches(data: dict, fail) -> dict:
    values = {}
    for name, (section, default) in SWITCHES.items():
        value = data.get(section, {}).get(name, default) if isinstance(data.get(section), dict) \
            else default  # fmt: skip
        if not isinstance(value, bool):
            fail(f"[{section}] {name} must be true or false, got {value!r}", section, name)
        values[name] = bool(value)
    return values


def _check_top(data: dict, path: str, fail) -> None:
    if data.get("format", FORMAT) != FORMAT:
        fail(f"format must be {FORMAT}, got {data.get('format')!r}", None, "format")
    known: dict[str, set[str]] = {f.section: set() for f in FIELDS}
    known["model"] = set()
    for field in FIELDS:
        known[field.section].add(field.key)
    for name, (section, _) in SWITCHES.items():
        known[section].add(name)
    for key, value in data.items():
        if key in TOP_KEYS:
            continue
        if key not in known or not isinstance(value, dict):
            fail(f"unknown plant entry {key!r}", None, key, did_you_mean(key, known))
            continue
        for sub in value:
            if sub not in known[key]:
                fail(f"unknown field [{key}] {sub}", key, sub, did_you_mean(sub, known[key]))


def _locate(text: str, path: str, section: str | None, key: str | None) -> Span | None:
    """Where ``key`` is set in ``[section]`` (or a top-level ``[key]`` table), if found."""
    if key is None:
        return None
    current = None
    for number, line in enumerate(text.splitlines(), 1):
        header = re.match(r"\s*\[\s*([A-Za-z0-9_.-]+)\s*\]", line)
        if header:
            current = header.group(1)
            if section is None and current == key:
                column = line.index(key) + 1
                return Span(path, number, column, number, column + len(key), text)
            continue
        match = re.match(rf"\s*({re.escape(key)})\s*=", line)
        if match and current == section:
            column = match.start(1) + 1
            return Span(path, number, column, number, column + len(key), text)
    return None
