"""Orchestra resolution: includes, names, inheritance, families, units → specs.

This module resolves orchestra files only (``.orc``: sticks, drums,
controllers, strokes and families); scores are resolved by
:mod:`drumc.lang.score`, which loads their orchestra through
:func:`load_orchestra`.  All semantic errors of the orchestra (and of the
files it includes) go into one :class:`~drumc.lang.fields.Collector` and are
raised together with :func:`~drumc.errors.raise_collected`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import memo
from ..controller import Controller
from ..dynamics import LEVELS, DynamicsTable
from ..errors import DrumcError, ParameterError, SourceError, did_you_mean, raise_collected
from ..kit import Kit
from ..models import DEFAULT_MODEL, MODELS, model_of
from ..physics.stick import DRUM_PRESETS, STICK_PRESETS, Drum, Stick
from ..resources import data_dir
from ..sources import read_text
from . import arms, ast
from . import fields as f
from . import strokes as s
from .parser import parse_orchestra


@dataclass(frozen=True, eq=False)
class Orchestra:
    """Everything an orchestra declares, by name, as engine objects."""

    strokes: dict
    sticks: dict = field(default_factory=lambda: dict(STICK_PRESETS))
    drums: dict = field(default_factory=lambda: dict(DRUM_PRESETS))
    controllers: dict = field(default_factory=dict)
    spans: dict = field(default_factory=dict)  # stroke name → declaration span
    files: tuple[str, ...] = ()
    dynamics: DynamicsTable = field(default_factory=DynamicsTable)
    kit: Kit | None = None  # the arms and drums of a kit orchestra (``arm`` lines), else None

    def controller(self, name: str | None = None, node=None) -> Controller:
        """The named controller, the only one declared, or the default Controller()."""
        if name is None:
            if len(self.controllers) > 1:
                names = ", ".join(sorted(self.controllers))
                raise f.fail(
                    f"the orchestra declares several controllers ({names}); "
                    "choose one with `controller NAME`",
                    node,
                )
            return next(iter(self.controllers.values()), Controller())
        if name not in self.controllers:
            raise f.fail(f"unknown controller {name!r}", node, did_you_mean(name, self.controllers))
        return self.controllers[name]

    def context(self) -> f.Context:
        return f.Context(self.sticks, self.drums)


def find_orchestra(name: str, relative_to: Path | None) -> Path:
    """``name`` (``rdp``, ``my.orc``, ``../x``) next to ``relative_to``, else shipped."""
    # Only .orc files: an include never reads (or quotes in an error) another file.
    candidates = [name] if name.endswith(".orc") else [name + ".orc"]
    folders = ([relative_to] if relative_to is not None else []) + [data_dir("orchestra")]
    for folder in folders:
        for candidate in candidates:
            path = folder / candidate
            if path.is_file():
                return path.resolve()
    raise FileNotFoundError(name)


def load_orchestra(path: str | Path) -> Orchestra:
    """Read, parse and resolve the orchestra file at ``path``.

    A watch session (``memo.ACTIVE``) keeps each resolved orchestra with the
    bytes of every file it read, and reuses it while none of them changed.
    """
    text = read_text(path, "orchestra")
    if memo.ACTIVE is None:
        return resolve_orchestra(parse_orchestra(text, str(path)))
    key = ("orchestra", str(path), memo.digest(text))
    kept = memo.ACTIVE.get(key, lambda: None)
    if kept is not None and all(_file_digest(f) == d for f, d in kept[1]):
        return kept[0]
    orchestra = resolve_orchestra(parse_orchestra(text, str(path)))
    memo.ACTIVE.put(key, (orchestra, tuple((f, _file_digest(f)) for f in orchestra.files)))
    return orchestra


def _file_digest(file: str) -> bytes | None:
    try:
        return memo.digest(Path(file).read_bytes())
    except OSError:
        return None


def resolve_orchestra(tree: ast.OrchestraFile) -> Orchestra:
    """Resolve a parsed orchestra (and its includes) into an :class:`Orchestra`."""
    resolver = _Resolver()
    resolver.file(tree, ())
    raise_collected(resolver.errors)
    playable = {k: v for k, v in resolver.strokes.items() if not k.startswith("_")}
    return Orchestra(
        playable,
        resolver.ctx.sticks,
        resolver.ctx.drums,
        resolver.controllers,
        resolver.spans,
        tuple(resolver.files),
        resolver.dynamics_table,
        arms.kit_of(resolver.arms, resolver.ctx.drums, resolver.sounds),
    )


class _Resolver:
    def __init__(self):
        self.errors = f.Collector()
        self.ctx = f.Context(dict(STICK_PRESETS), dict(DRUM_PRESETS))
        self.strokes: dict = {}
        self.controllers: dict = {}
        self.spans: dict = {}
        self.files: list[str] = []
        self.declared: dict = {}
        self.dynamics_table = DynamicsTable()
        self.dynamics_at = None  # the span of the orchestra's dynamics line, once read
        self.arms: dict = {}  # arm name → drumc.kit.Arm, in declaration order
        self.sounds: dict = {}  # drum name → drumc.kit.Sound

    def file(self, tree: ast.OrchestraFile, stack: tuple[str, ...]) -> None:
        key = _file_key(tree.file)
        self.files.append(tree.file)
        for statement in tree.statements:
            self.where = (stack + (key,), tree.file)  # the include chain and file of `statement`
            with self.errors.statement():
                self.statement(statement)

    def statement(self, st) -> None:
        """Resolve one statement through ``HANDLERS`` (declarations: ``DECLARATIONS``)."""
        handler = HANDLERS.get(type(st))
        if handler is None:
            raise f.fail(f"an orchestra cannot hold a {type(st).__name__}", st)
        handler(self, st)

    def declaration(self, st: ast.Decl) -> None:
        handler = DECLARATIONS.get(st.kind)
        if handler is None:
            raise f.fail(f"an orchestra cannot declare a {st.kind!r}", st)
        handler(self, st)

    # ------------------------------------------------------------ includes
    def include(self, st: ast.Include) -> None:
        stack, file = self.where
        here = Path(file).parent if not file.startswith("<") else Path.cwd()
        try:
            path = find_orchestra(st.path, here)
        except FileNotFoundError:
            raise f.fail(
                f"cannot find orchestra file {st.path!r} (looked next to "
                f"{file!r} and in the shipped orchestras)",
                st,
            ) from None
        key = _file_key(str(path))
        if key in stack:
            chain = " -> ".join(Path(k).name for k in stack[stack.index(key) :] + (key,))
            raise f.fail(f"include cycle: {chain}", st)
        if str(path) in self.files:
            return  # included twice along different branches: its names already exist
        try:
            text = read_text(path, "orchestra")
        except SourceError:
            raise  # a bad byte, reported at its own line and column
        except DrumcError as error:
            raise f.fail(error.message, st) from None
        self.file(parse_orchestra(text, str(path)), stack)

    # ------------------------------------------------------------ declarations
    def _declare(self, kind: str, name: str, node) -> None:
        """Names are declared once; built-in presets (miniball, snare) may be redeclared."""
        where = self.declared.get((kind, name))
        if where is not None:
            raise f.fail(f"{kind} {name!r} is already declared at {where}", node)
        self.declared[(kind, name)] = node.span

    def stick(self, st: ast.Decl) -> None:
        keys = {
            "length": "length",
            "pivot": "length",
            "com": "length",
            "thumb": "length",
            "mass": "mass",
        }
        self.ctx.sticks[st.name] = self._geometry(st, self.ctx.sticks, Stick, keys, "stick")

    def drum(self, st: ast.Decl) -> None:
        keys = {"height": "length", "restitution": "fraction"}
        sound_args = tuple(a for a in st.args if a.key in arms.SOUND_KEYS)
        st = dataclasses.replace(st, args=tuple(a for a in st.args if a not in sound_args))
        self.ctx.drums[st.name] = self._geometry(st, self.ctx.drums, Drum, keys, "drum")
        self.sounds[st.name] = arms.sound(sound_args, self.sounds.get(_parent(st)), self.ctx)

    def arm(self, st: ast.Decl) -> None:
        self._declare("arm", st.name, st)
        self.arms[st.name] = arms.arm(st, _argmap(st.args, self.errors), self.ctx, self.controllers)

    def _geometry(self, st, table, cls, keys, kind):
        try:
            return self._geometry_of(st, table, cls, keys, kind)
        except (DrumcError, f.Abandoned):
            self.ctx.broken.add((kind, st.name))  # its users get no "unknown" error
            raise

    def _geometry_of(self, st, table, cls, keys, kind):
        self._declare(kind, st.name, st)
        args = _argmap(st.args, self.errors)
        base, base_failed = None, False
        try:
            base = self._base(args, table, kind, st.name)
        except DrumcError as error:  # report it with the fields' own errors
            self.errors.append(error)
            base_failed = True
        values = {}
        for key, arg in args.items():
            if key not in keys:
                hint = did_you_mean(key, list(keys) + ["from"])
                self.errors.fail(f"a {kind} has no field {key!r}", arg, hint)
                continue
            try:
                values[key] = f.quantity(arg.value, keys[key], key, self.ctx)
            except DrumcError as error:
                self.errors.append(f.at(arg, error))
        if base_failed:
            raise f.Abandoned
        try:
            if base is not None:
                return dataclasses.replace(base, **values)
            missing = [k for k in keys if k not in values and k != "restitution"]
            if missing:
                raise f.fail(f"{kind} {st.name!r} needs {', '.join(missing)} (or from=...)", st)
            return cls(**values)
        except ParameterError as error:
            raise f.at(st, error) from None

    def _base(self, args: dict, table: dict, kind: str, own: str | None = None):
        parent = args.pop("from", None)
        if parent is None:
            return None
        if not isinstance(parent.value, ast.Name):
            raise f.fail(f"from= must name a {kind}", parent)
        name = parent.value.name
        if name == own and name not in table:
            raise f.fail(f"{kind} {name!r} cannot inherit from itself", parent.value)
        if name in table:
            return table[name]
        if (kind, name) in self.declared:
            raise f.Abandoned  # the parent's own errors are already reported
        known = set(table) | {n for k, n in self.declared if k == kind}
        raise f.fail(f"unknown {kind} {name!r}", parent.value, did_you_mean(name, known))

    def controller(self, st: ast.Decl) -> None:
        self._declare("controller", st.name, st)
        args = _argmap(st.args, self.errors)
        base = self._base(args, self.controllers, "controller", st.name) or Controller()
        values = {"name": st.name}
        for key, arg in args.items():
            try:
                values.update(_controller_field(key, arg, self.ctx))
            except DrumcError as error:
                self.errors.append(f.at(arg, error))
        controller = dataclasses.replace(base, **values)
        if controller.min_angle >= controller.max_angle:
            raise f.fail("controller min_angle must be below max_angle", st)
        self.controllers[st.name] = controller

    def dynamics(self, st: ast.DynamicsDecl) -> None:
        """The dynamics table: the default, with the levels (and accent) this line gives."""
        if self.dynamics_at is not None:
            raise f.fail(f"the orchestra already has a dynamics line at {self.dynamics_at}", st)
        self.dynamics_at = st.span
        speeds, accent = list(self.dynamics_table.speeds), self.dynamics_table.accent
        for key, arg in _argmap(st.args, self.errors).items():
            try:
                if key in LEVELS:
                    what = f"dynamics {key}"
                    speeds[LEVELS.index(key)] = f.quantity(arg.value, "speed", what, self.ctx)
                elif key == "accent":
                    accent = f.quantity(arg.value, "number", "dynamics accent", self.ctx)
                else:
                    hint = did_you_mean(str(key), (*LEVELS, "accent"))
                    self.errors.fail(
                        f"dynamics takes the levels {' '.join(LEVELS)} and accent=, not {key!r}",
                        arg,
                        hint,
                    )
            except DrumcError as error:
                self.errors.append(f.at(arg, error))
        try:
            self.dynamics_table = DynamicsTable(tuple(speeds), accent)
        except ParameterError as error:
            raise f.at(st, error) from None

    # ------------------------------------------------------------ strokes
    def stroke_line(self, st: ast.Decl) -> None:
        self.stroke(st.name, _argmap(st.args, self.errors), st)

    def stroke(self, name: str, args: dict, node, scales: dict | None = None) -> None:
        self._declare("stroke", name, node)
        self.spans[name] = node.span
        model_arg = args.pop("model", None)
        parent = self._base(args, self.strokes, "stroke", name)
        model = model_of(parent).name if parent is not None else DEFAULT_MODEL
        if model_arg is not None:
            wanted = getattr(model_arg.value, "name", None)
            if wanted not in MODELS:
                raise f.fail(
                    f"model must be one of {', '.join(MODELS)}",
                    model_arg,
                    did_you_mean(str(wanted), MODELS),
                )
            if parent is not None and wanted != model:
                raise f.fail(
                    f"stroke inherits a {model} stroke; it cannot be a {wanted}", model_arg
                )
            model = wanted
        self.ctx.rate = parent.rate if parent is not None else 1000
        base = s.values_of(parent) if parent is not None else {}
        errors = f.Collector()  # this stroke's: it is built only without any
        values = {**base, **s.convert_fields(model, args, self.ctx, errors)}
        defaults = MODELS[model].spec()
        for attr, (k, arg) in (scales or {}).items():
            try:
                values[attr] = s.scale_profile(values.get(attr, getattr(defaults, attr)), k, arg)
            except (ParameterError, AttributeError) as error:
                errors.fail(f"cannot scale {attr!r}: {error}", arg)
        self.errors.extend(errors)
        if not errors:
            self.strokes[name] = s.build(model, values, node)

    def family(self, st: ast.Family) -> None:
        first = len(self.errors)
        try:
            self._family_levels(st)
        finally:
            # Every level repeats the family line's errors: report each once.
            self.errors[first:] = _unique(self.errors[first:])

    def _family_levels(self, st: ast.Family) -> None:
        levels = _levels(st)
        args = _argmap(st.args, self.errors)
        per_level = {
            k: _spread(a, a.value, len(levels))
            for k, a in args.items()
            if isinstance(a.value, (ast.Range, ast.ListValue))
        }
        for i, level in enumerate(levels):
            level_args, scales = {}, {}
            for key, arg in args.items():
                value = per_level[key][i] if key in per_level else arg.value
                if key.endswith("_scale"):
                    scales[key[: -len("_scale")]] = (_plain(value), arg)
                else:
                    level_args[key] = ast.Arg(key, value, arg.span)
            try:
                self.stroke(f"{st.name}_{level}", level_args, st, scales)
            except DrumcError as error:
                self.errors.append(error)
            except f.Abandoned:
                return


# Each handler takes its own statement type.
HANDLERS: dict[type, Callable[..., None]] = {
    ast.Include: _Resolver.include,
    ast.Family: _Resolver.family,
    ast.Decl: _Resolver.declaration,
    ast.DynamicsDecl: _Resolver.dynamics,
}
DECLARATIONS: dict[str, Callable[[_Resolver, ast.Decl], None]] = {  # ast.Decl.kind → handler
    "stick": _Resolver.stick,
    "drum": _Resolver.drum,
    "controller": _Resolver.controller,
    "stroke": _Resolver.stroke_line,
    "arm": _Resolver.arm,
}


def _parent(st: ast.Decl) -> str | None:
    """The name a declaration's ``from=`` gives, if any."""
    return next(
        (a.value.name for a in st.args if a.key == "from" and isinstance(a.value, ast.Name)), None
    )


def _unique(errors: list[DrumcError]) -> list[DrumcError]:
    seen, out = set(), []
    for error in errors:
        span = error.span
        key = (error.message, None if span is None else (span.file, span.line, span.column))
        if key not in seen:
            seen.add(key)
            out.append(error)
    return out


_POSITIVE = ("max_speed", "max_accel", "counts_per_rad")


def _controller_field(key: str, arg: ast.Arg, ctx: f.Context) -> dict:
    kinds = {
        "min_angle": "angle",
        "max_angle": "angle",
        "max_speed": "speed",
        "max_accel": "angular_accel",
        "zero": "number",
        "counts_per_rad": "number",
    }
    value = arg.value
    if key in kinds:
        number = f.quantity(value, kinds[key], key, ctx)
        if key in _POSITIVE and not (math.isfinite(number) and number > 0):
            raise f.fail(f"{key} must be a positive number, got {number:g}", arg)
        return {key: number}
    if key == "rate":
        return {"rate": f.rate(value, key, ctx)}
    if key == "counts_per_rev":
        number = f.quantity(value, "number", key, ctx)
        if not (math.isfinite(number) and number > 0):
            raise f.fail(f"{key} must be a positive number, got {number:g}", arg)
        return {"counts_per_rad": number / (2 * np.pi)}
    if key == "direction":
        q = f.quantity(value, "number", key, ctx) if isinstance(value, ast.Quantity) else None
        if q not in (1.0, -1.0):
            raise f.fail("direction must be 1 or -1", arg)
        return {"direction": int(q)}
    if key in ("integer", "float") and value is None:
        return {"integer": key == "integer"}
    if key == "plant":
        return {"plant": _plant_file(arg)}
    known = list(kinds) + ["rate", "counts_per_rev", "direction", "integer", "float", "from"]
    known.append("plant")
    raise f.fail(f"a controller has no field {key!r}", arg, did_you_mean(key, known))


def _plant_file(arg: ast.Arg) -> str:
    """The plant file a controller names: beside its orchestra file, else shipped."""
    if not isinstance(arg.value, ast.String):
        raise f.fail('plant takes a quoted file name, e.g. plant="rdp.plant.toml"', arg)
    name = arg.value.text
    here = Path(arg.span.file).parent if arg.span and not arg.span.file.startswith("<") else None
    for folder in ([here] if here else []) + [data_dir("orchestra")]:
        if (folder / name).is_file():
            return str((folder / name).resolve())
    raise f.fail(f"cannot find the plant file {name!r}", arg)


def _argmap(args, errors: f.Collector) -> dict:
    out: dict = {}
    for arg in args:
        if arg.key in out:
            errors.fail(f"{arg.key!r} is given twice", arg)
        out[arg.key] = arg
    return out


def _levels(st: ast.Family) -> tuple[str, ...]:
    for name in (st.first, st.last):
        if name not in LEVELS:
            raise f.fail(
                f"unknown dynamic level {name!r}; levels are {' '.join(LEVELS)}",
                st,
                did_you_mean(name, LEVELS),
            )
    i, j = LEVELS.index(st.first), LEVELS.index(st.last)
    if j < i:
        raise f.fail(f"dynamic levels run soft to loud: write {st.last}..{st.first}", st)
    return LEVELS[i : j + 1]


def _spread(arg: ast.Arg, value: ast.Range | ast.ListValue, n: int) -> list:
    """One value per level of ``arg``'s ``value``: a range lo..hi spaced evenly,
    or a list with n items."""
    if isinstance(value, ast.Range):
        lo, hi = value.lo, value.hi
        if not (isinstance(lo, ast.Quantity) and isinstance(hi, ast.Quantity)):
            raise f.fail(f"{arg.key}=LO..HI needs two numbers", arg)
        if lo.unit and hi.unit and lo.unit != hi.unit:
            raise f.fail(f"{arg.key}=LO..HI needs one unit for both ends", arg)
        unit = hi.unit or lo.unit
        steps = np.linspace(lo.value, hi.value, n)
        return [ast.Quantity(float(v), unit, f"{v:g}{unit}", value.span) for v in steps]
    if len(value.items) != n or any(len(item.items) != 1 for item in value.items):
        raise f.fail(f"{arg.key} needs one value per dynamic level ({n})", arg)
    return [item.items[0] for item in value.items]


def _plain(value) -> float:
    if not isinstance(value, ast.Quantity) or value.unit not in ("", "%"):
        raise f.fail("a *_scale value is a plain factor or a percentage", value)
    return value.value / 100 if value.unit == "%" else value.value


def _file_key(file: str) -> str:
    return file if file.startswith("<") else str(Path(file).resolve())
