"""Value converters: syntax-tree values → the Python values of the engine.

Each converter takes an AST value (and a context for names and the sample
rate) and returns an SI value, or raises :class:`~drumc.errors.SourceError` at
the value's span.  They are shared by orchestra declarations and by per-note
overrides in scores.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from ..errors import DrumcError, ParameterError, SourceError, Span, did_you_mean
from ..limits import MAX_LENGTH_SAMPLES, MAX_RATE
from ..physics.profiles import ZERO, Constant, Curve, Profile, Pulse, Sum
from ..physics.spec import Restore
from ..physics.stick import MINIBALL, SNARE
from . import ast
from .units import convert, convert_samples, integer


def span_of(value) -> Span | None:
    return getattr(value, "span", None)


def fail(message: str, node, hint: str | None = None) -> SourceError:
    """The one way semantic errors are made: a SourceError at ``node``'s span."""
    return SourceError(message, span_of(node), hint)


def at(node, error: DrumcError) -> DrumcError:
    """Re-raise a ParameterError (or a span-less error) at ``node``."""
    if error.span is not None:
        return error
    return SourceError(error.message, span_of(node), error.hint)


class Abandoned(Exception):
    """Ends a statement whose errors are already collected: nothing more to report."""


class Collector(list[DrumcError]):
    """Every semantic error of a resolve, in the order found, raised together at the end
    (:func:`~drumc.errors.raise_collected`).

    ``fail(message, node)`` collects an error and goes on; a statement that
    cannot go on raises its error instead, or ``Abandoned`` when its error is
    already collected; :meth:`statement` collects the one and quietly ends the
    other.
    """

    def fail(self, message: str, node, hint: str | None = None) -> None:
        self.append(fail(message, node, hint))

    @contextlib.contextmanager
    def statement(self) -> Iterator[None]:
        try:
            yield
        except DrumcError as error:
            self.append(error)
        except Abandoned:
            pass


@dataclass
class Context:
    """What converters may look up: declared sticks and drums, the current rate."""

    sticks: dict = field(default_factory=dict)
    drums: dict = field(default_factory=dict)
    rate: float = 1000.0
    # The angle the name `head` stands for: the drumhead θ_max of the default stick and drum.
    head: float = SNARE.theta_max(MINIBALL)
    # (thing, name) of declarations that failed: using one is not an unknown name.
    broken: set = field(default_factory=set)


def quantity(value, kind: str, what: str, ctx: Context) -> float:
    if kind == "angle" and isinstance(value, ast.Name) and value.name == "head":
        return ctx.head
    if not isinstance(value, ast.Quantity):
        raise fail(f"{what} must be a number with a unit", value)
    return convert(value, kind, ctx.rate, what)


def scalar(kind):
    """Converter for a quantity of ``kind`` (angle, speed, time, number, …)."""

    def conv(value, what, ctx):
        return quantity(value, kind, what, ctx)

    return conv


def samples(value, what, ctx) -> int:
    if not isinstance(value, ast.Quantity):
        raise fail(f"{what} must be a length in samples (smp) or a time (s, ms)", value)
    n = convert_samples(value, ctx.rate)
    if not 1 <= n <= MAX_LENGTH_SAMPLES:
        raise fail(f"{what} must be in [1, {MAX_LENGTH_SAMPLES}] samples, got {n}", value)
    return n


def rate(value, what, ctx) -> int:
    hz = quantity(value, "frequency", what, ctx)
    if hz != int(hz) or not 1 <= hz <= MAX_RATE:
        raise fail(f"{what} must be a whole number of Hz in [1, {MAX_RATE}], got {hz:g}", value)
    return int(hz)


def whole(value, what, ctx) -> int:
    if not isinstance(value, ast.Quantity):
        raise fail(f"{what} must be a whole number", value)
    return integer(value, what)


def optional_angle(value, what, ctx) -> float | None:
    if isinstance(value, ast.Name) and value.name == "none":
        return None
    return quantity(value, "angle", what, ctx)


def choice(options: tuple[str, ...]):
    def conv(value, what, ctx) -> str:
        if not (isinstance(value, ast.Name) and value.name in options):
            name = getattr(value, "name", "")
            raise fail(
                f"{what} must be one of {', '.join(options)}",
                value,
                did_you_mean(name, options) if name else None,
            )
        return value.name

    return conv


def named(table_attr: str, thing: str):
    def conv(value, what, ctx):
        if not isinstance(value, ast.Name):
            raise fail(f"{what} must name a {thing}", value)
        table = getattr(ctx, table_attr)
        if (thing, value.name) in ctx.broken:
            raise fail(f"{thing} {value.name!r} cannot be used: its declaration has errors", value)
        if value.name not in table:
            raise fail(f"unknown {thing} {value.name!r}", value, did_you_mean(value.name, table))
        return table[value.name]

    return conv


def profile(kind: str, lo: float = -math.inf, hi: float = math.inf):
    """Converter for a time profile of ``kind`` (a number, curve(...), pulse(...) or a sum).

    Every value, curve point and pulse amplitude must lie in [lo, hi]: beyond
    that the engine's integrator crawls (or blows up) instead of failing.
    """

    def bounded(number: float, what: str, node) -> float:
        if not lo <= number <= hi:
            raise fail(f"{what} values must be in [{lo:g}, {hi:g}], got {number:g}", node)
        return number

    def conv(value, what, ctx) -> Profile:
        if isinstance(value, ast.Sum):
            return Sum(tuple(conv(term, what, ctx) for term in value.terms))
        if isinstance(value, ast.Quantity):
            return Constant(bounded(convert(value, kind, ctx.rate), what, value))
        if isinstance(value, ast.Name) and value.name in ("none", "zero"):
            return ZERO
        if isinstance(value, ast.Call) and value.name == "curve":
            return _curve(value, kind, ctx, lambda v, node: bounded(v, what, node))
        if isinstance(value, ast.Call) and value.name == "pulse":
            return _pulse(value, kind, ctx, lambda v, node: bounded(v, what, node))
        raise fail(f"{what} must be a number, curve(...), pulse(...) or a sum of them", value)

    return conv


def _curve(call: ast.Call, kind: str, ctx: Context, bounded) -> Curve:
    points, shapes = [], []
    for arg in call.args:
        items = list(arg.value.items) if isinstance(arg.value, ast.Seq) else []
        shape = "linear"
        if items and isinstance(items[0], ast.Name):
            shape = items[0].name
            items = items[1:]
        if arg.key is not None or len(items) != 2 or isinstance(items[1], ast.Name):
            raise fail("a curve point is [linear|step|exp] TIME VALUE, e.g. `exp 1.6s 180`", arg)
        value = bounded(convert(items[1], kind), items[1])
        points.append((quantity(items[0], "time", "curve time", ctx), value))
        shapes.append(shape)
    try:
        return Curve(tuple(points), tuple(shapes[1:]))
    except ParameterError as error:
        raise at(call, error) from None


_PULSE_KEYS = {
    "period": "time",
    "duty": "fraction",
    "amp": None,
    "amplitude": None,
    "phase": "time",
    "start": "time",
    "stop": "time",
}


def _pulse(call: ast.Call, kind: str, ctx: Context, bounded) -> Pulse:
    values = {}
    for arg in call.args:
        if arg.key not in _PULSE_KEYS:
            hint = did_you_mean(str(arg.key), _PULSE_KEYS)
            raise fail("pulse(...) takes period= duty= amp= [phase= start= stop=]", arg, hint)
        unit_kind = _PULSE_KEYS[arg.key] or kind
        key = "amplitude" if arg.key == "amp" else arg.key
        values[key] = quantity(arg.value, unit_kind, f"pulse {arg.key}", ctx)
        if key == "amplitude":
            bounded(values[key], arg.value)
    missing = [k for k in ("period", "duty", "amplitude") if k not in values]
    if missing:
        raise fail(f"pulse(...) needs {', '.join(missing)}", call)
    try:
        return Pulse(**values)
    except ParameterError as error:
        raise at(call, error) from None


_RESTORE_KEYS = {"target": "angle", "duration": "time", "at": "time"}  # and after= (impacts)


def restore(value, what, ctx) -> Restore | None:
    if isinstance(value, ast.Name) and value.name == "none":
        return None
    if not (isinstance(value, ast.Call) and value.name == "restore"):
        raise fail(f"{what} must be restore(target= duration= [at=|after=]) or none", value)
    values: dict[str, Any] = {}  # Restore fields by name
    for arg in value.args:
        if arg.key == "after":
            values["after_impacts"] = whole(arg.value, "restore after (impacts)", ctx)
        elif arg.key in _RESTORE_KEYS:
            values[arg.key] = quantity(arg.value, _RESTORE_KEYS[arg.key], f"restore {arg.key}", ctx)
        else:
            hint = did_you_mean(str(arg.key), [*_RESTORE_KEYS, "after"])
            raise fail("restore(...) takes target= duration= at= after=", arg, hint)
    if "at" in values and "after_impacts" in values:
        raise fail("restore(...) takes at= or after=, not both", value)
    if values.get("duration", 1.0) <= 0:
        raise fail("restore duration must be > 0 s", value)
    return Restore(**values)


def hits(value, what, ctx) -> tuple[tuple[float, float], ...]:
    if not isinstance(value, ast.ListValue):
        raise fail(f"{what} must be a list [TIME AMPLITUDE, ...]", value)
    out = []
    for item in value.items:
        time, amplitude = item.items if len(item.items) == 2 else (None, None)
        if not (isinstance(time, ast.Quantity) and isinstance(amplitude, ast.Quantity)):
            raise fail("a hit is TIME AMPLITUDE, e.g. `0.2s 0.5rad`", item)
        out.append((convert(time, "time", ctx.rate), convert(amplitude, "angle")))
    return tuple(out)
