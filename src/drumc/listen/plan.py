"""The listening-test plan: a TOML (or JSON) file, read and checked in full.

Everything that can be checked without audio is checked here, and all
problems of a plan are reported together (``raise_collected``).  Relative
paths are resolved against the plan's folder.  The format is documented in
docs/listening-test.md.
"""

from __future__ import annotations

import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from ..errors import DrumcError, Span, raise_collected
from ..limits import MAX_PARTICIPANTS
from ..sources import parse_table, read_text

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover - exercised on Python 3.10 only
    pass

FORMAT = 1
TOP_KEYS = {"format", "name", "participants", "seed", "sample_rate", "level", "duration", "pair"}
PAIR_KEYS = {"id", "stroke_type", "human", "robot"}
LEVEL_RULES = ("loudness", "gain")
SOURCE_KEYS = {
    "wav": {"wav"},
    "stroke": {"stroke", "snares", "seed", "sample", "duration", "delay"},
    "onsets": {"onsets", "snares", "seed", "sample", "duration", "delay"},
    "score": {"score", "note", "snares", "seed", "sample", "duration", "delay"},
}


@dataclass(frozen=True, slots=True)
class Level:
    """Level rule: ``loudness`` matches every stimulus to ``target_lufs`` (BS.1770);
    ``gain`` applies the same ``gain_db`` to every stimulus.  A stimulus whose
    peak would exceed ``peak_dbfs`` after the gain is an error."""

    rule: str = "loudness"
    target_lufs: float = -23.0
    gain_db: float = 0.0
    peak_dbfs: float = -1.0


DEFAULT_LEVEL = Level()


@dataclass(frozen=True, slots=True)
class Source:
    """One side of a pair: a WAV file, or audio rendered by drumc.

    kind "wav" (``path``), "stroke" (library ``name``), "onsets" (a
    ``time_s,speed_rad_s`` CSV at ``path``) or "score" (note ``note`` of the
    score at ``path``).  Rendering options: snares, seed, sample (WAV
    one-shot), duration (s; default: the partner's length), delay (s before
    the first impact's stroke time).
    """

    kind: str
    path: Path | None = None
    name: str | None = None
    note: int | None = None
    snares: bool = True
    seed: int = 0
    sample: Path | None = None
    duration: float | None = None
    delay: float = 0.0

    def describe(self) -> str:
        return str(self.name if self.kind == "stroke" else self.path)


@dataclass(frozen=True, slots=True)
class Pair:
    id: str
    stroke_type: str
    human: Source
    robot: Source
    span: Span | None = None


@dataclass(frozen=True, slots=True)
class Plan:
    path: Path
    name: str
    participants: int
    seed: int | None
    sample_rate: int
    level: Level
    duration: float | None
    pairs: tuple[Pair, ...]


def load_plan(path: str | Path) -> Plan:
    """Parse and validate a plan file (``.toml`` or ``.json``)."""
    path = Path(path)
    text = read_text(path, "plan")
    data = _parse(path, text)
    errors: list[DrumcError] = []
    check = _Checker(path, text, errors)
    check.keys(data, TOP_KEYS, "the plan")
    if data.get("format", FORMAT) != FORMAT:
        errors.append(
            check.error(f"unknown plan format {data['format']!r}; this drumc reads 1", "format")
        )
    plan = Plan(
        path=path,
        name=str(data.get("name", path.stem)),
        participants=check.integer(data, "participants", 1, MAX_PARTICIPANTS, required=True) or 1,
        seed=check.integer(data, "seed", 0, 2**63 - 1),
        sample_rate=check.integer(data, "sample_rate", 8000, 384_000) or 44100,
        level=_level(data.get("level", {}), check),
        duration=check.number(data, "duration", 0.4, 600.0),
        pairs=_pairs(data.get("pair"), check),
    )
    raise_collected(errors)
    return plan


def _short(value) -> str:
    """``repr(value)``, cut short: a 5,000-digit integer is not worth printing."""
    text = repr(value) if not isinstance(value, int) or abs(value) < 10**30 else "a huge integer"
    return text if len(text) <= 60 else text[:57] + "..."


def _parse(path: Path, text: str) -> dict:
    return parse_table(text, str(path), "plan")


def _level(data, check: _Checker) -> Level:
    if not isinstance(data, dict):
        check.errors.append(check.error("[level] must be a table", "level"))
        return Level()
    check.keys(data, {"rule", "target_lufs", "gain_db", "peak_dbfs"}, "[level]")
    rule = data.get("rule", "loudness")
    if rule not in LEVEL_RULES:
        check.errors.append(
            check.error(f"level rule {rule!r} is not one of {', '.join(LEVEL_RULES)}", "rule")
        )
    return Level(
        rule=rule,
        target_lufs=check.number(data, "target_lufs", -70.0, 0.0, DEFAULT_LEVEL.target_lufs),
        gain_db=check.number(data, "gain_db", -60.0, 60.0, DEFAULT_LEVEL.gain_db),
        peak_dbfs=check.number(data, "peak_dbfs", -60.0, 0.0, DEFAULT_LEVEL.peak_dbfs),
    )


def _pairs(data, check: _Checker) -> tuple[Pair, ...]:
    if not isinstance(data, list) or not data:
        check.errors.append(DrumcError(f"{check.path}: the plan has no [[pair]] entries"))
        return ()
    pairs, seen = [], set()
    for entry in data:
        pair = _pair(entry, check)
        if pair is None:
            continue
        if pair.id in seen:
            check.errors.append(
                DrumcError(
                    f"duplicate pair id {pair.id!r}",
                    check.find(f"id = {json.dumps(pair.id)}", last=True),
                )
            )
        seen.add(pair.id)
        pairs.append(pair)
    return tuple(pairs)


def _pair(entry, check: _Checker) -> Pair | None:
    if not isinstance(entry, dict):
        check.errors.append(DrumcError(f"{check.path}: every [[pair]] must be a table"))
        return None
    ident = entry.get("id")
    if not isinstance(ident, str) or not ident.strip():
        check.errors.append(check.error("every pair needs a non-empty string id", "pair"))
        return None
    span = check.find(f"id = {json.dumps(ident)}")
    check.keys(entry, PAIR_KEYS, f"pair {ident!r}", span)
    kind = entry.get("stroke_type")
    if not isinstance(kind, str) or not kind.strip():
        check.errors.append(DrumcError(f"pair {ident!r} needs a stroke_type tag", span))
    human = check.source(entry.get("human"), f"pair {ident!r} human", span, human=True)
    robot = check.source(entry.get("robot"), f"pair {ident!r} robot", span)
    if human is None or robot is None or not isinstance(kind, str):
        return None
    if human.path is not None and human.path == robot.path:
        check.errors.append(DrumcError(f"pair {ident!r}: human and robot are the same file", span))
    return Pair(ident, kind.strip(), human, robot, span)


class _Checker:
    """Typed field checks that record errors (with a best-effort line) and go on."""

    def __init__(self, path: Path, text: str, errors: list[DrumcError]):
        self.path, self.text, self.errors = path, text, errors

    def find(self, needle: str, last: bool = False) -> Span | None:
        """Span of the line that contains ``needle`` (TOML keeps no positions)."""
        squeeze = re.sub(r"\s+", "", needle)
        lines = self.text.splitlines()
        hits = [i for i, line in enumerate(lines) if squeeze in re.sub(r"\s+", "", line)]
        if not hits:
            return None
        i = hits[-1] if last else hits[0]
        return Span(
            str(self.path), i + 1, 1 + len(lines[i]) - len(lines[i].lstrip()), text=self.text
        )

    def error(self, message: str, key: str) -> DrumcError:
        return DrumcError(message, self.find(f"{key}=") or self.find(key))

    def keys(self, data: dict, allowed: set, where: str, span: Span | None = None) -> None:
        for key in sorted(set(data) - allowed):
            self.errors.append(
                DrumcError(
                    f"unknown key {key!r} in {where}; allowed: {', '.join(sorted(allowed))}",
                    span or self.find(f"{key}="),
                )
            )

    def integer(
        self, data: dict, key: str, low: int, high: int, required: bool = False
    ) -> int | None:
        value = data.get(key)
        if value is None:
            if required:
                self.errors.append(DrumcError(f"{self.path}: the plan needs {key} = N"))
            return None
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            self.errors.append(
                self.error(
                    f"{key} must be a whole number in {low}..{high:,} (got {_short(value)})", key
                )
            )
            return None
        return value

    def number(self, data: dict, key: str, low: float, high: float, default=None):
        value = data.get(key)
        if value is None:
            return default
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not (low <= value <= high)
        ):
            self.errors.append(
                self.error(f"{key} must be a number in {low}..{high} (got {_short(value)})", key)
            )
            return default
        return float(value)

    def source(self, value, where: str, span, human: bool = False) -> Source | None:
        if isinstance(value, str):
            value = {"wav": value}
        kinds = [k for k in SOURCE_KEYS if isinstance(value, dict) and k in value]
        if len(kinds) != 1:
            self.errors.append(
                DrumcError(
                    f"{where} must be a WAV path or a table with one of {', '.join(SOURCE_KEYS)}",
                    span,
                )
            )
            return None
        kind = kinds[0]
        if human and kind != "wav":
            self.errors.append(DrumcError(f"{where} must be a reference recording (WAV)", span))
            return None
        self.keys(value, SOURCE_KEYS[kind], where, span)
        return self._source(kind, value, where, span)

    def _source(self, kind: str, value: dict, where: str, span) -> Source | None:
        count = len(self.errors)
        target = value[kind]
        path = self._file(target, where, span) if kind != "stroke" else None
        name = target if kind == "stroke" else None
        if kind == "stroke" and not isinstance(target, str):
            self.errors.append(DrumcError(f"{where}: stroke must be a library stroke name", span))
        sample = self._file(value["sample"], where, span) if "sample" in value else None
        note = value.get("note")
        if kind == "score" and (isinstance(note, bool) or not isinstance(note, int) or note < 0):
            self.errors.append(DrumcError(f"{where}: note must be a note index >= 0", span))
        snares = value.get("snares", True)
        if not isinstance(snares, bool):
            self.errors.append(DrumcError(f"{where}: snares must be true or false", span))
        seed = self.integer(value, "seed", 0, 2**63 - 1) or 0  # absent or invalid (reported) -> 0
        duration = self.number(value, "duration", 0.4, 600.0)
        delay = self.number(value, "delay", 0.0, 60.0, 0.0)
        if len(self.errors) > count:
            return None
        return Source(kind, path, name, note, snares, seed, sample, duration, delay)

    def _file(self, value, where: str, span) -> Path | None:
        if not isinstance(value, str) or not value:
            self.errors.append(DrumcError(f"{where}: a file path must be a non-empty string", span))
            return None
        path = (self.path.parent / value).resolve()
        if not path.is_file():
            self.errors.append(
                DrumcError(f"{where}: file not found: {path}", self.find(json.dumps(value)) or span)
            )
            return None
        return path
