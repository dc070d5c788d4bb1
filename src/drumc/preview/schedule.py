"""Per-stroke PID gains (thesis 7.1): the gain table, its file, and the schedule per tick.

A gain table maps stroke names to (kp, ki, kd); notes of other strokes, rests
and the time before the first note use its default.  Each tick belongs to
the note whose note or preparation marker came last (a rest belongs to no
note), so a note's gains switch on when its preparation starts.  The file
is TOML, written by ``drumc tune`` as ``NAME.gains.toml``: one table
(``[default]``, ``[stroke.NAME]``) for one stick, or for a kit a table per arm
(``[arm.R.default]``, ``[arm.R.stroke.NAME]``, ...).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DrumcError, ParameterError, did_you_mean, raise_collected
from ..sources import parse_table, read_text
from ..stream import MotorStream
from .loop import GainChange
from .plant import FIELDS, Plant

FORMAT = 1
TABLE_KEYS = {"default", "stroke", "summary"}  # one table's; a kit's file: each under [arm.NAME]
FILE_KEYS = TABLE_KEYS | {"format", "arm"}
GAIN_FIELDS = {f.attr: f for f in FIELDS if f.attr in ("kp", "ki", "kd")}


@dataclass(frozen=True, slots=True)
class Gains:
    kp: float
    ki: float
    kd: float

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.kp, self.ki, self.kd)


@dataclass(frozen=True, eq=False)
class GainTable:
    """Gains per stroke name; ``default`` for everything else.

    figures: what ``drumc tune`` measured, kept in the file for the record
    (``{"summary": {"before": {...}, "after": {...}}, "stroke": {name: {...}}}``).
    """

    default: Gains
    strokes: dict[str, Gains]
    figures: dict = field(default_factory=dict)
    source: str | None = None
    section: str = ""  # where its tables are in the file: "" or, a kit arm's, "arm.R."

    def for_stroke(self, name: str | None) -> Gains:
        return self.strokes.get(name, self.default) if name is not None else self.default

    @classmethod
    def of_plant(cls, plant: Plant) -> GainTable:
        return cls(Gains(plant.kp, plant.ki, plant.kd), {})


def owners(stream: MotorStream) -> np.ndarray:
    """(n,) int: the index of the note each tick belongs to, −1 for none."""
    n = len(stream.angles)
    owner = np.full(n, -1, dtype=int)
    for marker, stop in _owner_spans(stream):
        start = min(max(round(marker.time * stream.rate), 0), n)
        owner[start:stop] = -1 if marker.kind == "rest" or marker.note is None else marker.note
    return owner


def _owner_spans(stream: MotorStream):
    n = len(stream.angles)
    markers = sorted(stream.markers, key=lambda m: m.time)
    for i, marker in enumerate(markers):
        stop = round(markers[i + 1].time * stream.rate) if i + 1 < len(markers) else n
        yield marker, min(max(stop, 0), n)


def note_strokes(stream: MotorStream) -> dict[int, str]:
    """Note index → stroke name, from the stream's note markers."""
    return {m.note: m.label for m in stream.markers if m.kind == "note" and m.note is not None}


def gain_schedule(stream: MotorStream, table: GainTable) -> np.ndarray:
    """(n, 3): kp, ki, kd at each tick of ``stream``, from the note owning the tick."""
    strokes = note_strokes(stream)
    owner = owners(stream)
    out = np.empty((len(owner), 3))
    out[:] = table.default.as_tuple()
    for note in np.unique(owner[owner >= 0]):
        out[owner == note] = table.for_stroke(strokes.get(int(note))).as_tuple()
    return out


class GainWindows:
    """``gain_schedule`` of any stretch of ticks, from the markers alone (never (n, 3) at once).

    ``window(lo, hi)`` is ``gain_schedule(stream, table)[lo:hi]``: tick i takes the
    gains of the last marker starting at or before it (the later one on a tie),
    as :func:`owners` lays them.
    """

    def __init__(self, stream: MotorStream, table: GainTable):
        n, rate = stream.length, stream.rate
        markers = sorted(stream.markers, key=lambda m: m.time)
        starts = [min(max(round(m.time * rate), 0), n) for m in markers]
        strokes = note_strokes(stream)
        gains = [
            table.default
            if m.kind == "rest" or m.note is None
            else table.for_stroke(strokes.get(m.note))
            for m in markers
        ]
        # A sentinel from tick 0: the default before the first marker.
        self.starts = np.array([0, *starts], dtype=np.int64)
        self.gains = np.array([g.as_tuple() for g in [table.default, *gains]], dtype=float)

    def __call__(self, lo: int, hi: int) -> np.ndarray:
        """(hi − lo, 3) kp, ki, kd of ticks lo .. hi − 1."""
        owner = np.searchsorted(self.starts, np.arange(lo, hi), side="right") - 1
        return self.gains[owner]


def gain_changes(schedule: np.ndarray, repeat: int = 1) -> list[GainChange]:
    """The ticks where a (n, 3) schedule changes, for the loop (each tick ``repeat`` loop ticks)."""
    if len(schedule) == 0:
        return []
    changed = np.flatnonzero(np.any(np.diff(schedule, axis=0) != 0, axis=1)) + 1
    ticks = np.concatenate([[0], changed])
    return [GainChange(int(t) * repeat, *map(float, schedule[t])) for t in ticks]


def load_gains(path: str | Path) -> GainTable:
    """Read a gain table for one stick; every bad or missing gain is reported, naming its
    table and key.  A file of a table per arm (a kit's) is an error: see ``load_gain_file``."""
    gains = load_gain_file(path)
    if gains.single is None:
        raise ParameterError(
            f"{gains.path} holds a gain table per arm ({_arm_list(gains.arms)}), for a kit "
            "score; this score plays one stick"
        )
    return gains.single


@dataclass(frozen=True, eq=False)
class GainFile:
    """A gain file: one table for every arm alike (``single``), or a table per arm
    (``arms``, a kit's, each under ``[arm.NAME]``); exactly one of the two is given."""

    path: str
    single: GainTable | None
    arms: dict[str, GainTable]

    def for_arm(self, name: str) -> GainTable:
        """The table arm ``name`` plays with: its own, or the single table."""
        if self.single is not None:
            return self.single
        if name not in self.arms:
            raise ParameterError(self._missing([name]))
        return self.arms[name]

    def for_kit(self, arms: list[str], complete: bool = True) -> dict[str, GainTable]:
        """Each of a kit's ``arms`` → its table.  A table for an arm the kit lacks is an
        error naming the file and the arm, and so is an arm the file lacks, unless not
        ``complete``: then that arm is left out."""
        if self.single is not None:
            return {name: self.single for name in arms}
        errors: list[DrumcError] = []
        missing = [name for name in arms if name not in self.arms]
        if missing and complete:
            errors.append(ParameterError(self._missing(missing)))
        for name in self.arms:
            if name not in arms:
                errors.append(
                    ParameterError(
                        f"{self.path}: [arm.{_key(name)}]: the kit has no arm {name}; "
                        f"its arms are {', '.join(arms)}",
                        hint=did_you_mean(name, arms),
                    )
                )
        raise_collected(errors)
        return {name: self.arms[name] for name in arms if name in self.arms}

    def _missing(self, names: list[str]) -> str:
        which = ", ".join(f"[arm.{_key(n)}]" for n in names)
        arm = "arm" if len(names) == 1 else "arms"
        return (
            f"{self.path} has no gain table for {arm} {', '.join(names)} ({which}); it holds "
            f"{_arm_list(self.arms)} ('drumc tune SCORE --arm NAME' tunes one arm into it)"
        )


def _arm_list(arms) -> str:
    names = list(arms)
    return f"arm{'s' if len(names) != 1 else ''} {', '.join(names)}"


def load_gain_file(path: str | Path) -> GainFile:
    """Read a gain file, one table or a table per arm; every bad or missing gain is
    reported, naming its table and key (``[arm.R.stroke.single] kp_nm_per_rad``)."""
    path = str(path)
    data = parse_table(read_text(path, "gain table"), path, "gain table")
    errors: list[DrumcError] = []
    if data.get("format") != FORMAT:
        found = data.get("format")
        errors.append(ParameterError(f"{path}: format must be {FORMAT}, got {found!r}"))
    for key in sorted(set(data) - FILE_KEYS):
        hint = did_you_mean(key, FILE_KEYS)
        errors.append(ParameterError(f"{path}: a gain table has no {key!r}", hint=hint))
    if "arm" not in data:
        single = _table(data, "", path, errors)
        raise_collected(errors)
        assert single is not None  # _table gives None only with an error
        return GainFile(path, single, {})
    both = sorted(TABLE_KEYS & set(data))
    if both:
        errors.append(
            ParameterError(
                f"{path}: a gain file holds one table for every arm ([default], "
                f"[stroke.NAME]) or a table per arm ([arm.NAME.default], ...), not both: "
                f"it has [{both[0]}] and [arm]"
            )
        )
    entries = data["arm"]
    if not isinstance(entries, dict) or not entries:
        errors.append(ParameterError(f"{path}: [arm] must hold a table per arm, [arm.NAME]"))
        entries = {}
    arms: dict[str, GainTable] = {}
    for name, entry in entries.items():
        where = f"arm.{_key(name)}"
        if not isinstance(entry, dict):
            errors.append(
                ParameterError(f"{path}: [{where}] must be a table with [{where}.default]")
            )
            continue
        for key in sorted(set(entry) - TABLE_KEYS):
            hint = did_you_mean(key, TABLE_KEYS)
            errors.append(ParameterError(f"{path}: [{where}] has no {key!r}", hint=hint))
        table = _table(entry, f"{where}.", path, errors)
        if table is not None:
            arms[name] = table
    raise_collected(errors)
    return GainFile(path, None, arms)


def _table(data: dict, section: str, path: str, errors: list) -> GainTable | None:
    """One table's default, strokes and figures, its sections under ``section``."""
    default = _gains(data.get("default"), f"[{section}default]", path, errors)
    entries = data.get("stroke") or {}
    if not isinstance(entries, dict):
        errors.append(ParameterError(f"{path}: [{section}stroke] must hold a table per stroke"))
        entries = {}
    strokes: dict[str, Gains] = {}
    for name, entry in entries.items():
        gains = _gains(entry, f"[{section}stroke.{_key(name)}]", path, errors)
        if gains is not None:  # None only with an error, raised by the caller
            strokes[name] = gains
    summary = data.get("summary", {})
    if not isinstance(summary, dict):
        errors.append(ParameterError(f"{path}: [{section}summary] must be a table"))
        summary = {}
    if default is None:
        return None
    figures = {"summary": summary, "stroke": _figures(entries)}
    return GainTable(default, strokes, figures, path, section)


def _gains(entry, where: str, path: str, errors: list) -> Gains | None:
    if not isinstance(entry, dict):
        errors.append(ParameterError(f"{path}: missing table {where} with kp, ki and kd"))
        return None
    values = {}
    for attr, spec in GAIN_FIELDS.items():
        if spec.key not in entry:
            errors.append(ParameterError(f"{path}: missing {where} {spec.key} ({spec.meaning})"))
            continue
        problem = spec.check(entry[spec.key])
        if problem:
            errors.append(ParameterError(f"{path}: {where} {spec.key} {problem}"))
        else:
            values[attr] = float(entry[spec.key])
    return Gains(**values) if len(values) == 3 else None


def _figures(strokes: dict) -> dict:
    keys = {f.key for f in GAIN_FIELDS.values()}
    return {
        name: {k: v for k, v in e.items() if k not in keys}
        for name, e in strokes.items()
        if isinstance(e, dict)
    }


def format_gains(table: GainTable, header: str) -> str:
    """The TOML text of ``table`` (its figures included), ``header`` as a leading comment."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    lines += [f"format = {FORMAT}", ""]
    lines += _table_lines(table, "")
    return "\n".join(lines)


def format_arm_gains(tables: dict[str, GainTable], header: str) -> str:
    """The TOML text of a kit's tables, arm name → table, each under ``[arm.NAME]``."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    lines += [f"format = {FORMAT}", ""]
    for name, table in tables.items():
        lines += [f"# arm {name}", *_table_lines(table, f"arm.{_key(name)}.")]
    return "\n".join(lines)


def _table_lines(table: GainTable, section: str) -> list[str]:
    lines = [f"[{section}default]", *_gain_lines(table.default), ""]
    for name in sorted(table.strokes):
        lines += [f"[{section}stroke.{_key(name)}]", *_gain_lines(table.strokes[name])]
        for key, value in table.figures.get("stroke", {}).get(name, {}).items():
            lines.append(f"{key} = {_inline(value)}")
        lines.append("")
    for key, value in table.figures.get("summary", {}).items():
        if isinstance(value, dict):
            body = [f"{k} = {_value(v)}" for k, v in value.items()]
            lines += [f"[{section}summary.{_key(key)}]", *body, ""]
    return lines


def _gain_lines(gains: Gains) -> list[str]:
    # Full precision: a tracked run can turn on one encoder count, so the gains
    # read back must be exactly the ones the figures were measured with.
    return [f"{GAIN_FIELDS[a].key} = {getattr(gains, a)!r}" for a in ("kp", "ki", "kd")]


def _key(name: str) -> str:
    return name if name.replace("_", "").replace("-", "").isalnum() else f'"{name}"'


def _value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(round(value, 6)) if np.isfinite(value) else ("nan" if value != value else "inf")
    if value is None:
        return '"none"'
    return repr(value) if isinstance(value, int) else f'"{value}"'


def _inline(value) -> str:
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_value(v)}" for k, v in value.items()) + " }"
    return _value(value)
