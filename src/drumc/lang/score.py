"""Score resolution: orchestra, meters and tempo, stroke names, carry, units.

The result, :class:`ResolvedScore`, still holds positions symbolically
(``+``, ``^+1b``, offsets inside motifs); :mod:`drumc.place` turns it into
exact times.  All semantic errors of the score are reported together.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal, TypeVar

from ..controller import Controller
from ..dynamics import DynamicMark, DynamicsMap, NoteDynamic, velocity_speed
from ..errors import (
    DrumcError,
    ParameterError,
    SourceError,
    Span,
    collected,
    did_you_mean,
    in_source_order,
    raise_collected,
    warn_at,
)
from ..limits import MAX_NESTING, MAX_NOTES, MAX_ORIGIN_S, MAX_REPEAT
from ..physics.spec import StrokeSpec
from ..program import Anchor, Ornament, Sticking
from ..records import maker
from ..timing import MeterChange, TempoMap, TempoPoint, check_meter
from . import arms, ast
from . import fields as f
from . import options as opt
from . import strokes as s
from .fastpath import SharedArgs, own
from .includes import read_library
from .options import DYNAMIC_KEYS, NOTE_KEYS, OPTIONS, ORNAMENT_KEYS, Carried
from .resolve import Orchestra, find_orchestra, load_orchestra
from .units import Duration, TimeUnit, integer, time_or_beats

_PLAY_KEYS = ("stretch", "dur", "reverse")
STICKINGS = ("auto", "written")
T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class When:
    """A start: ``kind`` abs | after_end | after_start, ``value`` in ``unit`` s or b.

    ``top``: an absolute beat counted from bar 1 (not from the enclosing block).
    ``inherits``: the position has no unit of its own (``+``, ``^+``, a bare 0),
    so it counts on the clock of the event before it (see ``drumc.place``)."""

    kind: Literal["abs", "after_end", "after_start"]
    unit: TimeUnit = "s"
    value: float = 0.0
    top: bool = False
    inherits: bool = False


@dataclass(frozen=True, slots=True)
class RNote:
    when: When
    stroke: str
    spec: StrokeSpec
    stretch: float = 1.0
    dur: Duration | None = None
    range: tuple[float, float] | None = None
    reverse: bool = False
    anchor: Anchor = "auto"
    ring: bool = False
    span: Span | None = field(default=None, compare=False)
    dynamic: NoteDynamic | None = None
    ornament: Ornament | None = None  # spacing=, grace=, bounces=, over= (drumc.ornament)
    arm: str | None = None  # the arm that plays it (a kit): None, drumc chooses
    drum: str | None = None  # the drum it strikes: None, the arm's first
    shift: float = 0.0  # s from its written position (shift=): a grace note's lead


_new_note = maker(RNote)  # RNote(...) with every field in order, in half the time
# The RNote fields a note's options set, in field order; anchor and ring None: the
# ``anchor`` and ``tails`` in force where the note is written.
_OPTION_FIELDS = (
    "stretch", "dur", "range", "reverse", "anchor", "ring", "dynamic", "ornament", "shift",
)  # fmt: skip
_OPTION_DEFAULTS = {
    **{f.name: f.default for f in fields(RNote) if f.name in _OPTION_FIELDS},
    "anchor": None,
    "ring": None,
}


@dataclass(frozen=True, slots=True)
class RRest:
    when: When
    duration: Duration
    angle: float | None
    span: Span | None = field(default=None, compare=False)
    arm: str | None = None  # the arm that holds (a kit): None, every arm


@dataclass(frozen=True, slots=True)
class RPlay:
    when: When
    motif: str
    stretch: float = 1.0
    reverse: bool = False
    dur: Duration | None = None
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True, slots=True)
class RRepeat:
    when: When
    count: int
    every: Duration | None
    body: tuple[Event, ...]
    span: Span | None = field(default=None, compare=False)


Event = RNote | RRest | RPlay | RRepeat  # what the score's statements resolve to


@dataclass(frozen=True, eq=False)
class ResolvedScore:
    name: str
    source: str
    orchestra: Orchestra
    controller: Controller
    tempo_map: TempoMap
    home: float
    events: tuple[Event, ...]
    motifs: dict[str, tuple[Event, ...]]
    note_count: int
    dynamics: tuple[DynamicMark, ...] = ()  # the score's dynamics marks and hairpins
    sticking: Sticking = "written"
    metric: bool = False  # the score counts in bars and beats (see _ScoreResolver._timing)
    pre_roll: bool = False  # metric with no origin line: bar 1 may move later (drumc.preroll)
    includes: tuple[str, ...] = ()  # the score files it includes (motif libraries)


def resolve_score(
    tree: ast.ScoreFile, orchestra: Orchestra | None = None, base_dir: Path | None = None
) -> ResolvedScore:
    """Resolve a parsed score; ``orchestra`` overrides the score's ``orchestra`` line."""
    score, errors = resolve_score_collecting(tree, orchestra, base_dir)
    raise_collected(errors)
    assert score is not None  # only a score with errors cannot be placed
    return score


def resolve_score_collecting(
    tree: ast.ScoreFile, orchestra: Orchestra | None = None, base_dir: Path | None = None
) -> tuple[ResolvedScore | None, list[DrumcError]]:
    """Resolve a parsed score without raising: (score, errors in line order).

    With errors, the score holds the statements that resolved, or is None when
    it cannot be placed safely (no orchestra, a tempo, meter or origin error
    that would move every later event, a motif cycle, too many notes); the
    placement errors of what remains can then be reported in the same run.
    """
    r = _ScoreResolver(tree, base_dir)
    try:
        r.run(orchestra)
    except DrumcError as error:  # the orchestra could not be loaded
        return None, in_source_order(getattr(error, "errors", [error]), tree.file)
    errors = in_source_order(r.errors, tree.file)
    return (r.score() if r.placeable else None), errors


class _ScoreResolver:
    def __init__(self, tree: ast.ScoreFile, base_dir: Path | None):
        self.tree = tree
        self.errors: list[DrumcError] = []
        if base_dir is None and not tree.file.startswith("<"):
            base_dir = Path(tree.file).resolve().parent
        self.base_dir = base_dir
        self.home = 0.0
        self.motifs: dict = {}
        self.dynamics: tuple[DynamicMark, ...] = ()
        self.events: tuple = ()
        self.count = 0
        self.placeable = False
        # The anchor and tails in force where the statement being resolved is written.
        self.anchor: Anchor = "auto"
        self.anchor_at: dict[int, Anchor] = {}  # id(top-level statement) → its anchor in force
        self.sticking: Sticking = "written"
        self.ring = False
        self.ring_at: dict[int, bool] = {}  # id(top-level statement) → ``tails ring`` in force
        self.metric = False
        self.pre_roll = False
        self._by_type: dict[type, list] | None = None
        self.library_motifs: list[ast.Motif] = []  # the motifs of included files
        self.includes: tuple[str, ...] = ()
        # A generated score writes the same stroke, options and offsets thousands of
        # times.  AST nodes compare (and hash) without their spans, so what converted
        # cleanly once is looked up by the nodes themselves; a conversion that failed is
        # never stored, so each failing note reports at its own span.
        self._note_memo: dict[tuple, tuple[StrokeSpec, dict[str, Any]]] = {}
        self._when_memo: dict[tuple, When] = {}
        # (line text, top) → what a note of that text resolves to (see ``note``).
        self._line_memo: dict[tuple[str, bool], tuple] = {}

    def score(self) -> ResolvedScore:
        file = self.tree.file
        return ResolvedScore(
            Path(file).stem if not file.startswith("<") else "score",
            file,
            self.orchestra,
            self.controller,
            self.tempo_map,
            self.home,
            self.events,
            self.motifs,
            self.count,
            self.dynamics,
            self.sticking,
            self.metric,
            self.pre_roll,
            self.includes,
        )

    def _of(self, cls) -> list:
        """The top-level statements of node class ``cls``, in file order."""
        if self._by_type is None:  # one pass over the file, not one per setting
            self._by_type = {}
            for st in self.tree.statements:
                self._by_type.setdefault(type(st), []).append(st)
        return list(self._by_type.get(cls, ()))

    def _guard(self, fn: Callable[..., T], *args: Any) -> T | None:
        try:
            return fn(*args)
        except DrumcError as error:
            self.errors.append(error)
            return None

    def run(self, orchestra: Orchestra | None) -> None:
        """The settings' readers (``SETTINGS``, in order), then the events in file order."""
        self.given = orchestra
        for st in self.tree.statements:
            if type(st) not in SETTINGS and type(st) not in EVENTS:
                self.errors.append(f.fail(f"a score cannot hold a {type(st).__name__}", st))
        for reader in dict.fromkeys(SETTINGS.values()):
            reader(self)
        body = [st for st in self.tree.statements if type(st) in EVENTS]
        self.events = self.block(body, top=True, prev=None)
        # Counted even after errors: placing what resolved must not blow up either.
        count = self._guard(self._count, self.events, ())
        self.count = count or 0
        self.placeable = self.timing_ok and count is not None

    # ------------------------------------------------------------ settings
    def _use_orchestra(self) -> None:
        self.orchestra = self._load_orchestra() if self.given is None else self.given
        self.ctx = self.orchestra.context()

    def _load_orchestra(self) -> Orchestra:
        uses = self._of(ast.UseOrchestra)
        for st in uses[1:]:
            self.errors.append(f.fail("only one orchestra statement per score", st))
        name = uses[0].name if uses else "rdp"
        try:
            return load_orchestra(find_orchestra(name, self.base_dir))
        except FileNotFoundError:
            where = uses[0] if uses else None
            self.errors.append(f.fail(f"cannot find orchestra {name!r}", where))
        except DrumcError as error:
            self.errors.append(error)
        # Without its orchestra nothing else in the score can be checked.
        raise collected(self.errors)

    def _use_controller(self) -> None:
        uses = self._of(ast.UseController)
        for st in uses[1:]:
            self.errors.append(f.fail("only one controller statement per score", st))
        st = uses[0] if uses else None
        kit = self.orchestra.kit
        if kit is not None and st is None:
            # Each arm has its own; the score's (sample units) is the first arm's.
            self.controller = next(iter(kit.arms.values())).controller
            return
        # Without a controller statement, an error (several to choose from) is the
        # orchestra line's, or the score's first line's.
        where = st or next(iter(self._of(ast.UseOrchestra)), None) or self._first_line()
        # On an error keep going with the default controller, to report the other errors.
        controller = self._guard(self.orchestra.controller, st.name if st else None, where)
        self.controller = controller or Controller()

    def _first_line(self) -> ast.Name:
        return ast.Name("", Span(self.tree.file, 1, 1, text=self.tree.text))

    def _timing(self) -> None:
        """The tempo map from every origin, meter and tempo statement; a score whose
        timing has errors is not placed (every later time would be wrong)."""
        before = len(self.errors)
        self.tempo_map = self._tempo_map()
        self.timing_ok = len(self.errors) == before
        # Metric: a tempo or meter line, or a note placed at a bar:beat.
        positions = (getattr(st, "position", None) for st in self.tree.statements)
        self.metric = bool(self._of(ast.Tempo) or self._of(ast.Meter)) or any(
            p is not None and p.kind == "barbeat" for p in positions
        )
        for st in self._of(ast.Origin)[1:]:
            self.errors.append(f.fail("only one origin and one home statement per score", st))
        # Bar 1 moves later by itself only in a metric score that does not place it.
        self.pre_roll = self.metric and not self._of(ast.Origin)

    def _home(self) -> None:
        homes = self._of(ast.Home)
        for st in homes[1:]:
            self.errors.append(f.fail("only one origin and one home statement per score", st))
        for st in homes[:1]:
            self.home = self._guard(f.quantity, st.angle, "angle", "home angle", self.ctx) or 0.0

    def _tempo_map(self) -> TempoMap:
        origin = 0.0
        for st in self._of(ast.Origin)[:1]:
            origin = self._guard(f.quantity, st.time, "time", "origin", self.ctx) or 0.0
            if not 0 <= origin <= MAX_ORIGIN_S:
                self.errors.append(f.fail(f"origin must be in [0, {MAX_ORIGIN_S:g}] s", st.time))
                origin = 0.0
        meters = self._checked(self._of(ast.Meter), self._meter, lambda ms: TempoMap((), ms))
        self.grid = TempoMap((), meters)
        points = self._checked(self._of(ast.Tempo), self._tempo, lambda ps: TempoMap(ps, meters))
        return TempoMap(points, meters, origin)

    def _checked(self, statements, convert, build) -> list:
        """Convert statements one by one, keeping those that still make a valid map;
        an error is reported at the statement that breaks it."""
        kept: list = []
        for st in statements:
            item = self._guard(convert, st)
            if item is None:
                continue
            try:
                build(kept + [item])
            except ParameterError as error:
                self.errors.append(f.at(st, error))
                continue
            kept.append(item)
        return kept

    def _meter(self, st: ast.Meter) -> MeterChange:
        bar = 1
        if st.position is not None:
            if st.position.kind != "barbeat" or st.position.beat != 1:
                raise f.fail("a meter changes at the start of a bar: BAR:1", st)
            bar = st.position.bar
        match = re.fullmatch(r"(\d+)/(\d+)", st.signature.text)
        if not match:
            raise f.fail("a meter is written N/D, e.g. 3/4 or 6/8", st.signature)
        num, den = int(match[1]), int(match[2])
        try:
            check_meter(num, den)
        except ParameterError as error:
            raise f.at(st.signature, error) from None
        return MeterChange(bar, num, den)

    def _beat_of(self, position: ast.Position, what: str) -> float:
        if position.kind == "barbeat":
            try:
                return self.grid.bar_beat_to_beats(position.bar, position.beat)
            except ParameterError as error:
                raise f.at(position, error) from None
        if position.kind == "abs" and position.offset is not None and position.offset.unit == "b":
            return position.offset.value
        raise f.fail(f"{what} must be at a bar:beat (5:1) or a beat (16b)", position)

    def _tempo(self, st: ast.Tempo) -> TempoPoint:
        beat = 0.0 if st.position is None else self._beat_of(st.position, "a tempo change")
        bpm = opt.bpm(st.bpm)
        if st.ramp_to is None or st.until is None:  # the grammar gives both or neither
            return TempoPoint(beat, bpm)
        until = self._beat_of(st.until, "a tempo ramp's end")
        if until <= beat:
            raise f.fail("a tempo ramp must end after it starts", st.until)
        return TempoPoint(beat, bpm, opt.bpm(st.ramp_to), until)

    def _dynamics(self) -> None:
        """Every dynamics mark and hairpin; one starting inside a hairpin is an error."""
        marks = [m for m in map(self._guard_mark, self._of(ast.Dynamics)) if m is not None]
        dmap = DynamicsMap(tuple(marks), self.tempo_map)
        for mark, message in dmap.overlaps():
            self.errors.append(SourceError(message, mark.span))
        self.dynamics = tuple(marks)

    def _guard_mark(self, st: ast.Dynamics) -> DynamicMark | None:
        return self._guard(self._mark, st)

    def _mark(self, st: ast.Dynamics) -> DynamicMark:
        unit, at = ("s", 0.0) if st.position is None else self._mark_at(st.position)
        table = self.orchestra.dynamics
        level = opt.level(st.level, "a dynamics mark")
        mark = DynamicMark(at, unit, table.speed(level), level, span=st.span)
        if st.to is None or st.until is None:  # the grammar gives both or neither
            return mark
        to = opt.level(st.to, "a hairpin's end")
        until_unit, until = self._mark_at(st.until)
        if until_unit != unit:
            raise f.fail("a hairpin starts and ends in the same units (bar:beat or s)", st.until)
        if until <= at:
            raise f.fail("a hairpin must end after it starts", st.until)
        return replace(mark, to=table.speed(to), to_label=to, until=until)

    def _mark_at(self, position: ast.Position) -> tuple[str, float]:
        """A dynamics position: ("b", beats) for bar:beat or Nb, ("s", seconds) for a time."""
        if position.kind == "barbeat" or (
            position.kind == "abs" and position.offset is not None and position.offset.unit == "b"
        ):
            return "b", self._beat_of(position, "a dynamics mark")
        if position.kind != "abs" or position.offset is None:
            raise f.fail(
                "a dynamics mark is at a bar:beat (5:1), a beat (16b) or a time (12s)", position
            )
        return time_or_beats(position.offset, self.controller.rate)

    def _anchors(self) -> None:
        """Like tempo state, ``anchor`` and ``tails`` hold for the statements written after."""
        mode: Anchor = "auto"
        ring = False
        for st in self.tree.statements:
            if isinstance(st, ast.Anchor):
                node = ast.Name(st.mode, st.mode_span or st.span)
                mode = self._guard(opt.anchor_mode, node, "anchor") or mode
            if isinstance(st, ast.Tails):
                node = ast.Name(st.mode, st.mode_span or st.span)
                found = self._guard(opt.tails_mode, node)
                ring = ring if found is None else found
            self.anchor_at[id(st)] = mode
            self.ring_at[id(st)] = ring

    def _sticking(self) -> None:
        """``sticking auto``: drumc chooses the arm of every note that names none."""
        uses = self._of(ast.StickingMode)
        for st in uses[1:]:
            self.errors.append(f.fail("only one sticking statement per score", st))
        for st in uses[:1]:
            if st.mode not in STICKINGS:
                hint = did_you_mean(st.mode, STICKINGS)
                self.errors.append(f.fail("sticking is auto or written", st, hint))
            elif self.orchestra.kit is None and st.mode == "auto":
                self.errors.append(f.fail("sticking auto needs a kit orchestra (arm lines)", st))
            else:
                self.sticking = "auto" if st.mode == "auto" else "written"

    def _includes(self) -> None:
        """``include "FILE"``: the motifs of score files (libraries), with their anchors."""
        library = read_library(self.tree, self.base_dir, self.errors)
        self.library_motifs = library.motifs
        self.anchor_at.update(library.anchors)
        self.includes = tuple(library.files)

    def _motifs(self) -> None:
        defs = self.library_motifs + self._of(ast.Motif)
        for st in defs:
            if st.name in self.motifs:
                self.errors.append(f.fail(f"motif {st.name!r} is defined twice", st))
            self.motifs[st.name] = ()
        for st in defs:
            # A motif's notes keep the anchor in force where the motif is written.
            self.anchor = self.anchor_at.get(id(st), "auto")
            self.ring = self.ring_at.get(id(st), False)
            self.motifs[st.name] = self.block(st.body, top=False, prev=None)

    # ------------------------------------------------------------ events
    def block(
        self, statements: Iterable[ast.ScoreStatement], top: bool, prev: Carried
    ) -> tuple[Event, ...]:
        """Resolve events in order; ``prev`` is what a note may carry from (see ``note``)."""
        out: list[Event] = []
        for st in statements:
            if top:
                self.anchor = self.anchor_at.get(id(st), self.anchor)
                self.ring = self.ring_at.get(id(st), self.ring)
            resolved = self._guard(self.event, st, top, prev)
            if resolved is not None:
                event, prev = resolved
                out.append(event)
        return tuple(out)

    def event(self, st: ast.ScoreStatement, top: bool, prev: Carried) -> tuple[Event, Carried]:
        """(resolved event, what the next note carries from), through ``EVENTS``."""
        handler = EVENTS.get(type(st))
        if handler is None:
            raise f.fail(f"a motif or repeat cannot hold a {type(st).__name__}", st)
        return handler(self, st, top, prev)

    def _when(self, st, top: bool) -> When:
        return self.when(st.position, top) if st.position is not None else When("after_end")

    def when(self, position: ast.Position, top: bool) -> When:
        if position.kind == "barbeat" or position.offset is None:
            return self._convert_when(position, top)
        self.unitless(position.offset, "position")  # a warning at each note's own span
        key = (position, top)
        when = self._when_memo.get(key)
        if when is None:
            when = self._when_memo[key] = self._convert_when(position, top)
        return when

    def _convert_when(self, position: ast.Position, top: bool) -> When:
        if position.kind == "barbeat":
            if not top:
                raise f.fail(
                    "bar:beat is absolute; inside a motif or repeat write an offset "
                    "such as 1b, 0.5s or +",
                    position,
                )
            return When("abs", "b", self._beat_of(position, "a note"), True)
        if position.offset is None:
            return When(position.kind, inherits=True)
        unit, value = time_or_beats(position.offset, self.controller.rate)
        if value < 0:
            raise f.fail("a start position cannot be negative", position)
        bare_zero = not position.offset.unit and value == 0
        return When(position.kind, unit, value, top, bare_zero)

    def unitless(self, q: ast.Value | None, what: str) -> None:
        """Warn at a bare number in a metric score: it is seconds, not beats."""
        if not self.metric or not isinstance(q, ast.Quantity) or q.unit or q.value == 0:
            return
        warn_at(
            f"a bare number is seconds: this {what} is {q.value:g} s, not {q.value:g} beats",
            q.span,
            hint=f"write {q.text}s to keep seconds, or {q.text}b for beats",
        )

    def note(self, st: ast.Note, top: bool, prev: Carried) -> tuple[RNote, Carried]:
        if st.key is not None:
            known_line = self._line_memo.get((st.key, top))
            if known_line is not None:
                return self._note_again(st, top, known_line)
        st = own(st)  # resolved in full: its errors and warnings at its own line
        stroke, carried = opt.carry(st, prev)
        args, arm, drum = arms.note_arm(st, carried, self.orchestra.kit)
        when = self.when(st.position, top)
        if "dur" in args:
            self.unitless(args["dur"].value, "dur=")  # a warning at each note's own span
        key = (stroke, *args.values())
        known = self._note_memo.get(key)
        if known is None:
            errors: list = []
            known = self._note_fields(stroke, st, args, errors)
            if errors:
                self.errors.extend(errors)
            else:
                self._note_memo[key] = known
        if st.key is not None and key in self._note_memo:  # resolved without an error
            # A bar:beat is resolved afresh each time (``when`` does not keep it either).
            again = None if st.position.kind == "barbeat" else when
            self._line_memo[(st.key, top)] = (again, stroke, known, arm, drum)
        return self._new(st, when, stroke, known, arm, drum), (stroke, carried)

    def _note_again(self, st: ast.Note, top: bool, known_line: tuple) -> tuple[RNote, Carried]:
        """A note whose line text resolved before (``_line_memo``): the same stroke,
        options and arm, with this line's span; its warnings at its own spans."""
        when, stroke, known, arm, drum = known_line
        if st.origin is not None:
            if when is not None and not self.metric:  # no bar:beat to convert, no warning
                return self._new(st, when, stroke, known, arm, drum), (stroke, SharedArgs(st))
            st = own(st)  # a bar:beat or a warning is reported at this line's spans
        position = st.position
        if when is None:
            when = self.when(position, top)
        elif position.offset is not None:
            self.unitless(position.offset, "position")
        carried = {a.key: a for a in st.args}  # what the next note may carry from
        if "dur" in carried:
            self.unitless(carried["dur"].value, "dur=")
        return self._new(st, when, stroke, known, arm, drum), (stroke, carried)

    def _new(self, st: ast.Note, when: When, stroke: str, known: tuple, arm, drum) -> RNote:
        spec, (stretch, dur, range_, reverse, anchor, ring, dynamic, ornament, shift) = known
        # Built once with its options (a dataclasses.replace per note cost a fifth
        # of resolving a large score).
        anchor = self.anchor if anchor is None else anchor
        ring = self.ring if ring is None else ring
        return _new_note(
            when, stroke, spec, stretch, dur, range_, reverse, anchor, ring, st.span,
            dynamic, ornament, arm, drum, shift,
        )  # fmt: skip

    def _note_fields(self, stroke: str, st: ast.Note, args: dict, errors: list) -> tuple:
        """(spec with the note's physics overrides, its ``_OPTION_FIELDS`` values)."""
        spec = self._spec(stroke, st)
        options = {k: a for k, a in args.items() if k in NOTE_KEYS}
        physics = tuple(a for k, a in args.items() if k not in NOTE_KEYS)
        spec = s.override(spec, physics, self.ctx, errors, NOTE_KEYS) if physics else spec
        values = self._note_options(options, errors)
        assert values.keys() <= _OPTION_DEFAULTS.keys()  # every option sets an RNote field
        return spec, tuple(values.get(name, default) for name, default in _OPTION_DEFAULTS.items())

    def _spec(self, stroke: str, st: ast.Note):
        strokes = self.orchestra.strokes
        if stroke not in strokes:
            where = st.stroke_span or st.span
            if stroke.startswith("_"):
                raise SourceError(f"{stroke!r} is a template, not a playable stroke", where)
            hint = did_you_mean(stroke, strokes)
            raise SourceError(f"unknown stroke {stroke!r}", where, hint)
        return strokes[stroke]

    def _note_options(self, options: dict, errors: list) -> dict[str, Any]:
        """The RNote fields the options set, by name (each option's own type)."""
        values: dict[str, Any] = {}
        for key, arg in options.items():
            try:
                values[key] = OPTIONS[key](arg, self.controller.rate)
            except DrumcError as error:
                errors.append(f.at(arg, error))
        if "stretch" in values and "dur" in values:
            errors.append(f.fail("give stretch= or dur=, not both", options["dur"]))
        given = {k: values.pop(k) for k in DYNAMIC_KEYS if k in values}
        if "dyn" in given and "vel" in given:
            errors.append(f.fail("give dyn= or vel=, not both", options["vel"]))
        asks = {k: values.pop(k) for k in ORNAMENT_KEYS if k in values}
        if "spacing" in asks and "over" in asks:
            errors.append(f.fail("give spacing= or over=, not both", options["over"]))
        ornament = self._ornament(asks, options) if asks else None
        values["dynamic"] = self._note_dynamic(given)
        values["ornament"] = ornament
        return values

    def _ornament(self, asks: dict, options: dict) -> Ornament:
        """A note's ornament targets; ``grace=`` through the orchestra's dynamics table."""
        grace = asks.get("grace")
        text = " ".join(_written(options[k]) for k in asks)
        return Ornament(
            spacing=asks.get("spacing"),
            grace=None if grace is None else self.orchestra.dynamics.speed(grace),
            bounces=asks.get("bounces"),
            over=asks.get("over"),
            text=text,
        )

    def _note_dynamic(self, given: dict) -> NoteDynamic | None:
        """A note's dyn=/vel= as a target speed, and its accent as the table's factor."""
        table = self.orchestra.dynamics
        accent = table.accent if given.get("accent") else 1.0
        if "dyn" in given:
            return NoteDynamic(table.speed(given["dyn"]), f"dyn={given['dyn']}", accent)
        if "vel" in given:
            return NoteDynamic(velocity_speed(given["vel"]), f"vel={given['vel']}", accent)
        return NoteDynamic(accent=accent) if accent != 1.0 else None

    def rest(self, st: ast.Rest, top: bool, prev: Carried) -> tuple[RRest, Carried]:
        when = self._when(st, top)
        self.unitless(st.duration, "rest duration")
        duration = opt.duration(st.duration, self.controller.rate, "rest duration")
        angle = None
        args, arm = arms.rest_arm(st.args, self.orchestra.kit)
        for arg in args:
            if arg.key != "angle":
                raise f.fail(f"a rest takes angle=, not {arg.key!r}", arg)
            angle = f.quantity(arg.value, "angle", "rest angle", self.ctx)
        return RRest(when, duration, angle, st.span, arm), prev

    def play(self, st: ast.Play, top: bool, prev: Carried) -> tuple[RPlay, Carried]:
        when = self._when(st, top)
        if st.motif not in self.motifs:
            raise f.fail(f"unknown motif {st.motif!r}", st, did_you_mean(st.motif, self.motifs))
        values: dict[str, Any] = {}  # RPlay fields by name: each option's own type
        for arg in st.args:
            if arg.key not in _PLAY_KEYS:
                hint = did_you_mean(str(arg.key), _PLAY_KEYS)
                raise f.fail(f"play takes stretch=, dur= and reverse, not {arg.key!r}", arg, hint)
            values[arg.key] = OPTIONS[arg.key](arg, self.controller.rate)
        if "stretch" in values and "dur" in values:
            raise f.fail("give stretch= or dur=, not both", st)
        return RPlay(when, st.motif, span=st.span, **values), prev

    def repeat(self, st: ast.Repeat, top: bool, prev: Carried) -> tuple[RRepeat, Carried]:
        when = self._when(st, top)
        count = integer(st.count, "a repeat count")
        if not 1 <= count <= MAX_REPEAT:
            raise f.fail(f"a repeat count must be in [1, {MAX_REPEAT}], got {count}", st.count)
        every = None
        for arg in st.args:
            if arg.key != "every":
                raise f.fail(f"repeat takes every=, not {arg.key!r}", arg)
            every = opt.duration(arg.value, self.controller.rate, "repeat every")
        body = self.block(st.body, top=False, prev=prev)
        return RRepeat(when, count, every, body, st.span), prev

    def _count(self, events, stack, depth: int = 0) -> int:
        total = 0
        for ev in events:
            if depth > MAX_NESTING:
                raise f.fail(
                    f"motifs and repeats nest more than {MAX_NESTING} deep here "
                    f"(a chain of motifs playing motifs counts each link)",
                    ev,
                )
            if isinstance(ev, RNote):
                total += 1
            elif isinstance(ev, RPlay):
                if ev.motif in stack:
                    chain = " -> ".join(stack[stack.index(ev.motif) :] + (ev.motif,))
                    raise f.fail(f"motif plays itself: {chain}", ev)
                total += self._count(self.motifs[ev.motif], stack + (ev.motif,), depth + 1)
            elif isinstance(ev, RRepeat):
                total += ev.count * self._count(ev.body, stack, depth + 1)
            if total > MAX_NOTES:
                raise f.fail(f"the score expands to more than {MAX_NOTES} notes", ev)
        return total


def _written(arg: ast.Arg) -> str:
    """``key=value`` as the score wrote it, for messages."""
    value = arg.value
    return f"{arg.key}={getattr(value, 'text', '') or getattr(value, 'name', '')}"


# Settings hold for the whole score wherever they are written, and one may need
# all of another (a tempo change needs every meter), so each reader takes every
# statement of its kinds, once and in this order, before any event is resolved.
SETTINGS: dict[type, Callable[[_ScoreResolver], None]] = {
    ast.UseOrchestra: _ScoreResolver._use_orchestra,
    ast.UseController: _ScoreResolver._use_controller,
    ast.Origin: _ScoreResolver._timing,
    ast.Meter: _ScoreResolver._timing,
    ast.Tempo: _ScoreResolver._timing,
    ast.Dynamics: _ScoreResolver._dynamics,
    ast.Home: _ScoreResolver._home,
    ast.Anchor: _ScoreResolver._anchors,
    ast.StickingMode: _ScoreResolver._sticking,
    ast.Tails: _ScoreResolver._anchors,
    ast.Include: _ScoreResolver._includes,
    ast.Motif: _ScoreResolver._motifs,
}
# Events are resolved in the order written, at the top and in motif and repeat
# bodies: handler(resolver, statement, top, prev) -> (event, prev), each handler
# taking its own statement type.
EVENTS: dict[type, Callable[..., tuple[Event, Carried]]] = {
    ast.Note: _ScoreResolver.note,
    ast.Rest: _ScoreResolver.rest,
    ast.Play: _ScoreResolver.play,
    ast.Repeat: _ScoreResolver.repeat,
}
