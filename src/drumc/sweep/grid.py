"""``GRID.toml``: the stroke parameters of a sweep and how its points are drawn.

    [stroke]                 base parameters of every point (PARAMETERS below)
    from = "gravity_f"       optional: start from a library stroke
    theta0 = 0.25
    [grid]                   one axis per parameter: a list, or {start, stop, num}
    theta0 = {start = -0.2, stop = 0.5, num = 8}
    restitution = [0.7, 0.8, 0.9]
    [sample]                 optional: n random points instead of the full product
    n = 1000                 (ranges drawn uniformly, lists by choice)
    seed = 1
    [render]                 what each point writes besides its results row
    stream = true            point-00042.angles.txt (rad, one per line, at the stroke rate)
    audio = true             point-00042.wav (drumc's synthesized snare)
    rate = 44100             audio rate
    seed = 0                 audio noise seed

Every problem is a DrumcError at the file's line and column where it can be found.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import frontend
from ..errors import DrumcError, ParameterError, SourceError, Span, did_you_mean
from ..physics.profiles import Constant
from ..physics.spec import BounceStroke, Restore, StrokeSpec
from ..physics.stick import STICK_PRESETS, Drum

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

MAX_POINTS = 10_000_000  # a larger grid is a typo (and would not fit in a results table)
TABLES = ("stroke", "grid", "sample", "render")
RENDER_KEYS = {"stream": bool, "audio": bool, "rate": int, "seed": int}
SAMPLE_KEYS = {"n": int, "seed": int}


def _number(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def _whole(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
        raise ParameterError(f"{name} must be a whole number, got {value!r}")
    return int(value)


def _flag(value, name: str) -> bool:
    if not isinstance(value, bool):
        raise ParameterError(f"{name} must be true or false, got {value!r}")
    return value


def _stick(value, name: str) -> str:
    if value not in STICK_PRESETS:
        raise ParameterError(
            f"{name} must name a stick preset, got {value!r}",
            hint=did_you_mean(str(value), STICK_PRESETS, list_all=True),
        )
    return value


def _drum(spec: BounceStroke, **changes) -> Drum:
    return dataclasses.replace(spec.drum, **changes)


def _restore(spec: BounceStroke, **changes) -> Restore | None:
    return dataclasses.replace(spec.restore or Restore(), **changes)


# parameter -> (value check, how it changes a BounceStroke)
PARAMETERS: dict[str, tuple[Callable, Callable]] = {
    "theta0": (_number, lambda s, v: dataclasses.replace(s, theta0=v)),
    "omega0": (_number, lambda s, v: dataclasses.replace(s, omega0=v)),
    "grip": (_number, lambda s, v: dataclasses.replace(s, grip=Constant(v))),
    "gravity": (_number, lambda s, v: dataclasses.replace(s, gravity=Constant(v))),
    "restitution": (_number, lambda s, v: dataclasses.replace(s, drum=_drum(s, restitution=v))),
    "drum_height": (_number, lambda s, v: dataclasses.replace(s, drum=_drum(s, height=v))),
    "length": (_whole, lambda s, v: dataclasses.replace(s, length_samples=v)),
    "rate": (_whole, lambda s, v: dataclasses.replace(s, rate=v)),
    "rest_threshold": (_number, lambda s, v: dataclasses.replace(s, rest_threshold=v)),
    "stick": (_stick, lambda s, v: dataclasses.replace(s, stick=STICK_PRESETS[v])),
    "restore": (
        _flag,
        lambda s, v: dataclasses.replace(s, restore=(s.restore or Restore()) if v else None),
    ),
    "restore_target": (_number, lambda s, v: dataclasses.replace(s, restore=_restore(s, target=v))),
    "restore_duration": (
        _number,
        lambda s, v: dataclasses.replace(s, restore=_restore(s, duration=v)),
    ),
}
WHOLE = ("length", "rate")  # sampled ranges of these are rounded


@dataclass(frozen=True)
class Render:
    stream: bool = False
    audio: bool = False
    rate: int = 44100
    seed: int = 0


@dataclass(frozen=True)
class Grid:
    """A parsed GRID.toml.  ``axes``: parameter -> values (list) or (start, stop, num)."""

    path: str
    base: BounceStroke
    axes: dict[str, tuple]
    ranges: dict[str, tuple[float, float]]  # the axes given as ranges, for sampling
    sample: tuple[int, int] | None  # (n, seed)
    render: Render

    @property
    def names(self) -> list[str]:
        return list(self.axes)

    def size(self) -> int:
        if self.sample is not None:
            return self.sample[0]
        return math.prod(len(v) for v in self.axes.values())

    def points(self) -> Iterator[dict]:
        """Each point's parameter values, {name: value}, in a fixed order."""
        if self.sample is None:
            for combo in itertools.product(*self.axes.values()):
                yield dict(zip(self.axes, combo, strict=True))
            return
        n, seed = self.sample
        rng = np.random.default_rng(seed)
        columns = {name: self._draw(name, rng, n) for name in self.axes}
        for i in range(n):
            yield {name: columns[name][i] for name in self.axes}

    def _draw(self, name: str, rng, n: int) -> list:
        if name in self.ranges:
            lo, hi = self.ranges[name]
            values = rng.uniform(min(lo, hi), max(lo, hi), n)
            return [int(round(v)) for v in values] if name in WHOLE else values.tolist()
        choices = self.axes[name]
        return [choices[int(k)] for k in rng.integers(0, len(choices), n)]

    def spec(self, values: dict) -> BounceStroke:
        """The bounce stroke of one point."""
        spec = self.base
        for name, value in values.items():
            spec = PARAMETERS[name][1](spec, value)
        return spec


def load_grid(path: str | Path) -> Grid:
    """Read and check GRID.toml; every error names the file (and line where it can)."""
    name = str(path)
    try:
        text = Path(name).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise DrumcError(f"cannot read grid {name!r}: {error}") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise SourceError(f"not valid TOML: {error}", _toml_span(name, text, str(error))) from None
    return _Reader(name, text).grid(doc)


def _toml_span(name: str, text: str, message: str) -> Span | None:
    found = re.search(r"line (\d+), column (\d+)", message)
    if not found:
        return None
    return Span(name, int(found.group(1)), int(found.group(2)), text=text)


class _Reader:
    """Checks one document, pointing errors at the line of the key concerned."""

    def __init__(self, name: str, text: str):
        self.name, self.text = name, text

    def fail(self, message: str, table: str | None, key: str | None, hint=None) -> SourceError:
        return SourceError(message, self._span(table, key), hint)

    def _span(self, table: str | None, key: str | None) -> Span | None:
        current = None
        for number, line in enumerate(self.text.splitlines(), 1):
            header = re.match(r"\s*\[\s*([\w.-]+)\s*\]", line)
            if header:
                current = header.group(1)
                if key is None and current == table:
                    return Span(self.name, number, line.index("[") + 1, text=self.text)
                continue
            found = re.match(r"\s*([\w-]+)\s*=", line)
            if key is not None and current == table and found and found.group(1) == key:
                column = line.index(key) + 1
                return Span(self.name, number, column, number, column + len(key), self.text)
        return Span(self.name, 1, 1, text=self.text) if table is None else None

    def grid(self, doc: dict) -> Grid:
        for table in doc:
            if table not in TABLES or not isinstance(doc[table], dict):
                raise self.fail(
                    f"unknown table [{table}] (a grid has {', '.join(f'[{t}]' for t in TABLES)})",
                    table,
                    None,
                    did_you_mean(table, TABLES),
                )
        base = self.base(doc.get("stroke", {}))
        axes, ranges = self.axes(doc.get("grid", {}))
        sample = self.sample(doc.get("sample"), ranges, axes)
        render = Render(**self.options("render", doc.get("render", {}), RENDER_KEYS))
        grid = Grid(self.name, base, axes, ranges, sample, render)
        if grid.size() > MAX_POINTS:
            raise self.fail(
                f"the grid has {grid.size()} points, more than {MAX_POINTS}", "grid", None
            )
        self.check_points(grid)
        return grid

    def known(self, table: str, key: str) -> None:
        if key not in PARAMETERS:
            raise self.fail(
                f"unknown parameter {key!r} in [{table}]",
                table,
                key,
                did_you_mean(
                    key, [*PARAMETERS, "from"] if table == "stroke" else PARAMETERS, list_all=True
                ),
            )

    def parameter(self, table: str, key: str, value):
        self.known(table, key)
        try:
            return PARAMETERS[key][0](value, key)
        except ParameterError as error:
            raise self.fail(error.message, table, key, error.hint) from None

    def base(self, table: dict) -> BounceStroke:
        spec = BounceStroke()
        if "from" in table:
            try:
                parent: StrokeSpec = frontend.stroke(str(table["from"]))
            except ParameterError as error:
                raise self.fail(error.message, "stroke", "from", error.hint) from None
            if not isinstance(parent, BounceStroke):
                raise self.fail(
                    f"stroke {table['from']!r} is not a bounce stroke", "stroke", "from"
                )
            spec = parent
        for key, value in table.items():
            if key != "from":
                spec = self.apply(spec, key, self.parameter("stroke", key, value), "stroke")
        return spec

    def apply(self, spec: BounceStroke, key: str, value, table: str) -> BounceStroke:
        try:
            return PARAMETERS[key][1](spec, value)
        except ParameterError as error:
            raise self.fail(error.message, table, key, error.hint) from None

    def axes(self, table: dict) -> tuple[dict, dict]:
        axes, ranges = {}, {}
        for key, value in table.items():
            if isinstance(value, dict):
                start, stop, num = self.range(key, value)
                values = np.linspace(start, stop, num).tolist()
                if key in WHOLE:
                    values = [int(round(v)) for v in values]
                axes[key] = tuple(self.parameter("grid", key, v) for v in values)
                ranges[key] = (start, stop)
            elif isinstance(value, list):
                if not value:
                    raise self.fail(f"[grid] {key} is an empty list", "grid", key)
                axes[key] = tuple(self.parameter("grid", key, v) for v in value)
            else:
                self.known("grid", key)
                raise self.fail(
                    f"[grid] {key} must be a list or a range {{start=…, stop=…, num=…}}, got "
                    f"{value!r} (a single value belongs in [stroke])",
                    "grid",
                    key,
                )
        return axes, ranges

    def range(self, key: str, value: dict) -> tuple[float, float, int]:
        self.known("grid", key)
        if PARAMETERS[key][0] not in (_number, _whole):
            raise self.fail(f"[grid] {key} takes a list of values, not a range", "grid", key)
        unknown = set(value) - {"start", "stop", "num"}
        missing = {"start", "stop", "num"} - set(value)
        if unknown or missing:
            raise self.fail(
                f"[grid] {key}: a range is {{start=…, stop=…, num=…}}"
                + (f"; unknown {', '.join(sorted(unknown))}" if unknown else "")
                + (f"; missing {', '.join(sorted(missing))}" if missing else ""),
                "grid",
                key,
            )
        try:
            start, stop = _number(value["start"], "start"), _number(value["stop"], "stop")
            num = _whole(value["num"], "num")
        except ParameterError as error:
            raise self.fail(f"[grid] {key}: {error.message}", "grid", key) from None
        if num < 1:
            raise self.fail(
                f"[grid] {key}: an empty range (num = {num}; need num >= 1)", "grid", key
            )
        if num > 1 and start == stop:
            raise self.fail(f"[grid] {key}: start and stop are both {start:g}", "grid", key)
        return start, stop, num

    def sample(self, table, ranges, axes) -> tuple[int, int] | None:
        if table is None:
            return None
        options = self.options("sample", table, SAMPLE_KEYS)
        if "n" not in options or options["n"] < 1:
            raise self.fail("[sample] needs n >= 1 (the number of points)", "sample", "n")
        if not axes:
            raise self.fail(
                "[sample] needs at least one axis in [grid] to draw from", "sample", None
            )
        return options["n"], options.get("seed", 0)

    def options(self, table: str, values: dict, known: dict) -> dict:
        out = {}
        for key, value in values.items():
            if key not in known:
                raise self.fail(
                    f"unknown key {key!r} in [{table}]",
                    table,
                    key,
                    did_you_mean(key, known, list_all=True),
                )
            kind = known[key]
            ok = (
                isinstance(value, bool)
                if kind is bool
                else (isinstance(value, int) and not isinstance(value, bool))
            )
            if not ok:
                wanted = "true or false" if kind is bool else "a whole number"
                raise self.fail(f"[{table}] {key} must be {wanted}, got {value!r}", table, key)
            out[key] = value
        if table == "render" and not 8000 <= out.get("rate", 44100) <= 384000:
            raise self.fail("[render] rate must be in 8000..384000 Hz", "render", "rate")
        return out

    def check_points(self, grid: Grid) -> None:
        """Build the corner points' specs now, so a bad value fails before any work."""
        corners = (
            [
                dict(zip(grid.axes, c, strict=True))
                for c in itertools.product(*[(v[0], v[-1]) for v in grid.axes.values()])
            ]
            if grid.axes
            else [{}]
        )
        for values in corners[:64]:
            try:
                spec = grid.spec(values)
                if spec.theta0 < spec.drum.theta_max(spec.stick):
                    raise ParameterError(
                        f"theta0 {spec.theta0:g} rad is below the drumhead "
                        f"({spec.drum.theta_max(spec.stick):.4f} rad)"
                    )
            except ParameterError as error:
                where = next((k for k in values), None)
                raise self.fail(
                    f"the point {values}: {error.message}", "grid" if where else "stroke", where
                ) from None
