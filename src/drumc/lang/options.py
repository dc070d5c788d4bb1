"""Note options (stretch, dur, range, reverse, anchor, ring, dyn, vel, accent, shift, and an
ornament's spacing, grace, bounces, over), durations and carry.

Small named converters from a note's arguments to placement values; each
error names the option and its valid range.
"""

from __future__ import annotations

from collections.abc import Mapping

from ..dynamics import LEVELS
from ..errors import ParameterError, did_you_mean
from ..limits import (
    MAX_BOUNCES,
    MAX_BPM,
    MAX_DURATION_S,
    MAX_SHIFT_S,
    MAX_VELOCITY,
    MIN_VELOCITY,
    check_stretch,
)
from ..program import Anchor
from . import ast
from . import fields as f
from .units import Duration, convert, time_or_beats

ORNAMENT_KEYS = ("spacing", "grace", "bounces", "over")  # options that make an Ornament
DYNAMIC_KEYS = ("dyn", "vel", "accent")  # options that make a NoteDynamic, not RNote fields
NOTE_KEYS = (
    "stretch",
    "dur",
    "range",
    "reverse",
    "anchor",
    "ring",
    "shift",
    *DYNAMIC_KEYS,
    *ORNAMENT_KEYS,
)
# Where a note's stroke begins / first hits / the default: impact in bars and beats.
ANCHORS: tuple[Anchor, ...] = ("start", "impact", "auto")
TAILS = {"ring": True, "cut": False}  # ``tails ring|cut``: may the next note cut a stroke short?
# What a note may carry from (``.``): the previous note's stroke and arguments (for a
# note that shares an earlier line's, a fastpath.SharedArgs).
Carried = tuple[str, Mapping[str | None, ast.Arg]] | None
_YES = {"yes": True, "true": True, "on": True, "no": False, "false": False, "off": False}


def bpm(q: ast.Quantity) -> float:
    if q.unit not in ("", "bpm"):
        raise f.fail(f"a tempo is in quarter notes per minute (bpm), got {q.text!r}", q)
    return q.value


def duration(q: ast.Value | None, rate: float, what: str) -> Duration:
    if not isinstance(q, ast.Quantity):
        raise f.fail(f"{what} must be a time (s, ms, smp) or beats (b)", q)
    unit, value = time_or_beats(q, rate, what)
    limit = MAX_DURATION_S if unit == "s" else MAX_DURATION_S * MAX_BPM / 60
    if not 0 < value <= limit:
        raise f.fail(f"{what} must be > 0 and at most {limit:g} {unit}", q)
    return unit, value


def _stretch(arg: ast.Arg, rate: float) -> float:
    value = arg.value
    if not isinstance(value, ast.Quantity) or value.unit:
        raise f.fail("stretch is a plain factor, e.g. stretch=1.5", arg)
    try:
        return check_stretch(value.value, "stretch")
    except ParameterError as error:
        raise f.at(arg, error) from None


def _dur(arg: ast.Arg, rate: float) -> Duration:
    return duration(arg.value, rate, "dur")


def _range(arg: ast.Arg, rate: float) -> tuple[float, float]:
    value = arg.value
    if not isinstance(value, ast.Range):
        raise f.fail("range is LO..HI, e.g. range=-0.26..0.35rad or range=head..20deg", arg)
    lo, hi = (_bound(b, value) for b in (value.lo, value.hi))
    if not lo < hi:
        raise f.fail(f"range needs lo < hi, got {lo:g}..{hi:g} rad", arg)
    return lo, hi


def _bound(bound, pair: ast.Range) -> float:
    """One end of an angle range; a unit on only one end applies to both."""
    if isinstance(bound, ast.Name):
        return f.quantity(bound, "angle", "range", f.Context())
    unit = bound.unit or getattr(pair.lo, "unit", "") or getattr(pair.hi, "unit", "")
    return convert(ast.Quantity(bound.value, unit, bound.text, bound.span), "angle")


def _flag(arg: ast.Arg, name: str) -> bool:
    if arg.value is None:
        return True
    if isinstance(arg.value, ast.Name) and arg.value.name in _YES:
        return _YES[arg.value.name]
    raise f.fail(f"{name} is a flag: {name}, {name}=yes or {name}=no", arg)


def _reverse(arg: ast.Arg, rate: float) -> bool:
    return _flag(arg, "reverse")


def _accent(arg: ast.Arg, rate: float) -> bool:
    return _flag(arg, "accent")


def level(value: ast.Value | ast.Arg | None, what: str) -> str:
    """A dynamic level name, ppp … fff; anything else is an error with a did-you-mean."""
    name = value.name if isinstance(value, ast.Name) else None
    if name in LEVELS:
        return name
    hint = did_you_mean(name, LEVELS) if name else None
    raise f.fail(f"{what} must be a dynamic level: {' '.join(LEVELS)}", value, hint)


def _dyn(arg: ast.Arg, rate: float) -> str:
    return level(arg.value if arg.value is not None else arg, "dyn")


def _vel(arg: ast.Arg, rate: float) -> int:
    value = arg.value
    number = value.value if isinstance(value, ast.Quantity) and not value.unit else None
    if number is None or number != int(number) or not MIN_VELOCITY <= number <= MAX_VELOCITY:
        raise f.fail(
            f"vel is a MIDI velocity, a whole number in {MIN_VELOCITY}..{MAX_VELOCITY}", arg
        )
    return int(number)


def anchor_mode(value: ast.Value, what: str) -> Anchor:
    """``start`` or ``impact``; anything else is an error with a did-you-mean."""
    name = value.name if isinstance(value, ast.Name) else None
    for anchor in ANCHORS:
        if name == anchor:
            return anchor
    hint = did_you_mean(name, ANCHORS) if name else None
    raise f.fail(f"{what} must be start, impact or auto", value, hint)


def tails_mode(value: ast.Name) -> bool:
    """``tails ring`` (True: strokes ring out) or ``tails cut`` (False, the default)."""
    if value.name in TAILS:
        return TAILS[value.name]
    raise f.fail("tails must be ring or cut", value, did_you_mean(value.name, TAILS))


def _ring(arg: ast.Arg, rate: float) -> bool:
    if arg.value is None:
        return True
    if isinstance(arg.value, ast.Name) and arg.value.name in _YES:
        return _YES[arg.value.name]
    raise f.fail("ring is a flag: ring, ring=yes or ring=no", arg)


def _anchor(arg: ast.Arg, rate: float) -> Anchor:
    if arg.value is None:
        raise f.fail("anchor takes a value: anchor=impact or anchor=start", arg)
    return anchor_mode(arg.value, "anchor")


def _shift(arg: ast.Arg, rate: float) -> float:
    """A clock-time displacement from the written position (a grace note's lead)."""
    value = arg.value
    if not isinstance(value, ast.Quantity) or time_or_beats(value, rate, "shift")[0] != "s":
        raise f.fail("shift is a time in s, ms or smp, e.g. shift=-25ms", arg)
    seconds = convert(value, "time", rate, "shift")
    if not -MAX_SHIFT_S <= seconds <= MAX_SHIFT_S:
        raise f.fail(f"shift must be within ±{MAX_SHIFT_S * 1000:g} ms, got {value.text}", arg)
    return seconds


def _spacing(arg: ast.Arg, rate: float) -> Duration:
    return duration(arg.value, rate, "spacing")


def _over(arg: ast.Arg, rate: float) -> Duration:
    return duration(arg.value, rate, "over")


def _grace(arg: ast.Arg, rate: float) -> str:
    return level(arg.value if arg.value is not None else arg, "grace")


def _bounces(arg: ast.Arg, rate: float) -> int:
    value = arg.value
    number = value.value if isinstance(value, ast.Quantity) and not value.unit else None
    if number is None or number != int(number) or not 1 <= number <= MAX_BOUNCES:
        raise f.fail(f"bounces is a whole number of hits in 1..{MAX_BOUNCES}", arg)
    return int(number)


OPTIONS = {
    "stretch": _stretch,
    "dur": _dur,
    "range": _range,
    "reverse": _reverse,
    "anchor": _anchor,
    "ring": _ring,
    "dyn": _dyn,
    "vel": _vel,
    "accent": _accent,
    "shift": _shift,
    "spacing": _spacing,
    "grace": _grace,
    "bounces": _bounces,
    "over": _over,
}


def carry(st: ast.Note, prev: Carried) -> tuple[str, dict[str | None, ast.Arg]]:
    """The note's stroke and arguments after carry: ``.`` as stroke takes the
    stroke and every field of the previous note; ``key=.`` takes that one field."""
    if st.stroke is not None:  # nothing carried: the common case, in one pass
        written = {a.key: a for a in st.args}
        if len(written) == len(st.args) and ast.Carry not in {type(a.value) for a in st.args}:
            return st.stroke, written
    if (st.stroke is None or any(isinstance(a.value, ast.Carry) for a in st.args)) and not prev:
        raise f.fail("nothing to carry: there is no previous note in this block", st)
    prev_stroke, prev_args = prev or ("", {})
    args = dict(prev_args) if st.stroke is None else {}
    given: set[str | None] = set()
    for arg in st.args:
        if arg.key in given:
            raise f.fail(f"{arg.key!r} is given twice", arg)
        given.add(arg.key)
        if isinstance(arg.value, ast.Carry):
            if arg.key not in prev_args:
                raise f.fail(f"nothing to carry: the previous note has no {arg.key}=", arg)
            args[arg.key] = prev_args[arg.key]
        else:
            args[arg.key] = arg
    return (prev_stroke if st.stroke is None else st.stroke), args
