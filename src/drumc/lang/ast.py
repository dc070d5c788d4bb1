"""Syntax trees of orchestra and score files, as frozen dataclasses.

Every node keeps its source span, but spans are excluded from equality, so a
parsed tree compares equal to one written by hand in a test.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from ..errors import Span


def _span():
    return field(default=None, compare=False, repr=False)


# ---------------------------------------------------------------- values
@dataclass(frozen=True, slots=True)
class Quantity:
    """A number with its unit as written: ``value`` is the bare number (SI not applied)."""

    value: float
    unit: str = ""
    text: str = ""
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Name:
    name: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class String:
    text: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Range:
    lo: Quantity | Name
    hi: Quantity | Name
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Seq:
    """Whitespace-separated simple items, e.g. one curve point ``exp 1.6s 180``."""

    items: tuple[Quantity | Name, ...]
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Arg:
    """``key=value``; a flag has ``value`` None; a positional call argument has ``key`` None."""

    key: str | None
    value: Value | None
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Call:
    name: str
    args: tuple[Arg, ...]
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class ListValue:
    items: tuple[Seq, ...]
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Sum:
    terms: tuple[Value, ...]
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Carry:
    """``.``: take this field from the previous note."""

    span: Span | None = _span()


Value = Quantity | Name | String | Range | Seq | Call | ListValue | Sum | Carry


# ---------------------------------------------------------------- orchestra
DECLARATIONS = ("stick", "drum", "controller", "stroke", "arm")  # the kinds of Decl


@dataclass(frozen=True, slots=True)
class Decl:
    """``stick``/``drum``/``controller``/``stroke``/``arm`` NAME key=value …

    ``kind`` is one of DECLARATIONS."""

    kind: str
    name: str
    args: tuple[Arg, ...] = ()
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Family:
    """``family NAME first..last key=value …``: one stroke per dynamic level."""

    name: str
    first: str
    last: str
    args: tuple[Arg, ...] = ()
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Include:
    path: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class DynamicsDecl:
    """``dynamics ppp=SPEED … fff=SPEED accent=FACTOR``: the orchestra's dynamics table."""

    args: tuple[Arg, ...] = ()
    span: Span | None = _span()


OrcStatement = Decl | Family | Include | DynamicsDecl


@dataclass(frozen=True, slots=True)
class OrchestraFile:
    statements: tuple[OrcStatement, ...]
    file: str = "<orchestra>"
    text: str = field(default="", compare=False, repr=False)


# ---------------------------------------------------------------- score
PositionKind = Literal["abs", "barbeat", "after_end", "after_start"]


@dataclass(frozen=True, slots=True)
class Position:
    """Where an event starts.

    kind: "abs" (``offset`` from the start: seconds, samples or beats),
    "barbeat" (``bar``:``beat``), "after_end" (``+`` with optional ``offset``),
    "after_start" (``^+offset``).
    """

    kind: PositionKind
    offset: Quantity | None = None
    bar: int = 0
    beat: float = 0.0
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Note:
    """``i POSITION STROKE key=value …``; ``stroke`` None means ``.`` (carry)."""

    position: Position
    stroke: str | None
    args: tuple[Arg, ...] = ()
    span: Span | None = _span()
    stroke_span: Span | None = _span()
    # The line's text (indent and comment aside), set by the parser's fast path for a
    # note that carries nothing: notes with the same text resolve alike.
    key: str | None = field(default=None, compare=False, repr=False)
    # Set by the fast path on a line whose text an earlier line had: the line of that
    # note, whose position and arguments this one shares (their spans are on that
    # line).  ``drumc.lang.fastpath.own`` gives such a note spans of its own.
    origin: int | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Rest:
    position: Position
    duration: Quantity
    args: tuple[Arg, ...] = ()
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Play:
    motif: str
    position: Position
    args: tuple[Arg, ...] = ()
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Repeat:
    count: Quantity
    position: Position | None
    args: tuple[Arg, ...]
    body: tuple[BodyStatement, ...]
    span: Span | None = _span()


BodyStatement = Note | Rest | Play | Repeat


@dataclass(frozen=True, slots=True)
class Motif:
    name: str
    body: tuple[BodyStatement, ...]
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class UseOrchestra:
    name: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class UseController:
    name: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Tempo:
    """``tempo [POS] BPM [-> BPM until POS]``: quarter notes per minute."""

    position: Position | None
    bpm: Quantity
    ramp_to: Quantity | None = None
    until: Position | None = None
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Meter:
    position: Position | None
    signature: Quantity
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Origin:
    """``origin TIME``: the clock time of bar 1, beat 1."""

    time: Quantity
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Home:
    """``home ANGLE``: where the stick waits before the first note and between notes."""

    angle: Quantity
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Anchor:
    """``anchor impact|start``: what the positions of the notes after it mean."""

    mode: str
    span: Span | None = _span()
    mode_span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Dynamics:
    """``dynamics [POS] LEVEL [-> LEVEL until POS]``: a level from POS on, or a hairpin."""

    position: Position | None
    level: Name
    to: Name | None = None
    until: Position | None = None
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class StickingMode:
    """``sticking auto|written``: whether drumc chooses the arm of notes that name none."""

    mode: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Tails:
    """``tails ring|cut``: whether the next note may cut a stroke's tail short."""

    mode: str
    span: Span | None = _span()
    mode_span: Span | None = _span()


ScoreStatement = (
    UseOrchestra
    | UseController
    | Tempo
    | Meter
    | Origin
    | Home
    | Anchor
    | Dynamics
    | StickingMode
    | Tails
    | Include
    | Motif
    | BodyStatement
)


@dataclass(frozen=True, slots=True)
class ScoreFile:
    statements: tuple[ScoreStatement, ...]
    file: str = "<score>"
    text: str = field(default="", compare=False, repr=False)
