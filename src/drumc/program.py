"""The resolved and placed score: every note at an exact time, ready to realize.

This is the hand-off from the language stages (parse → resolve → place) to
the compiler stages (realize → assemble → verify).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from .controller import Controller
from .dynamics import DynamicMark, NoteDynamic
from .errors import Span
from .kit import Kit
from .physics.spec import StrokeSpec
from .timing import TempoMap

# Who picks the arm of a note that names none (a kit): the first arm that reaches
# its drum ("written"), or drumc, alternating and taking a free hand ("auto").
Sticking = Literal["written", "auto"]
# What a note's position is: where its stroke begins, or where its first impact lands;
# "auto" (the default, resolved by placement): "impact" in bars and beats, "start" in seconds.
Anchor = Literal["start", "impact", "auto"]


@dataclass(frozen=True, slots=True)
class Ornament:
    """What a note asks of an ornament's design (``drumc.ornament``), each None where not
    asked: ``spacing`` between consecutive hits and ``over`` (the length the hits from
    the main one on fill) as durations ("s" or "b", value), ``grace`` the graces' speed
    as played (rad/s), ``bounces`` the hits from the main one on; ``text`` as written."""

    spacing: tuple[str, float] | None = None
    grace: float | None = None
    bounces: int | None = None
    over: tuple[str, float] | None = None
    text: str = ""


@dataclass(frozen=True, slots=True)
class PlacedNote:
    """One note: a stroke at ``start`` seconds, with the thesis's transforms.

    stretch: time factor (a requested duration is already turned into one);
    range: (lo, hi) rad for changeRange, or None to keep the stroke's own;
    beats: position in quarter-note beats when the note was placed metrically;
    anchor: what ``start`` is — "start", where the stroke begins, or "impact",
    where its first impact lands (the stroke then begins that much earlier);
    ring: the stroke may not be cut short by the next note (see ``drumc.tails``).
    """

    index: int
    start: float
    stroke: str
    spec: StrokeSpec
    stretch: float = 1.0
    range: tuple[float, float] | None = None
    reverse: bool = False
    beats: float | None = None
    span: Span | None = field(default=None, compare=False)
    anchor: Anchor = "start"
    dynamic: NoteDynamic | None = None  # its own dyn=/vel=/accent (drumc.solve)
    ornament: Ornament | None = None  # its ornament targets (drumc.ornament)
    # A kit's note: the arm that plays it and the drum it strikes (None: not chosen yet,
    # or a single-stick orchestra); ``auto``: drumc chose the arm (``sticking auto``).
    arm: str | None = None
    drum: str | None = None
    auto: bool = False
    ring: bool = False

    @property
    def duration(self) -> float:
        return self.spec.length_samples / self.spec.rate * self.stretch


@dataclass(frozen=True, slots=True)
class PlacedRest:
    """Hold the stick at ``angle`` rad from ``start`` for ``duration`` s."""

    start: float
    duration: float
    angle: float
    beats: float | None = None
    span: Span | None = field(default=None, compare=False)
    arm: str | None = None  # a kit's rest: the arm that holds, None for every arm


@dataclass(frozen=True, eq=False)
class Program:
    name: str
    source: str
    notes: tuple[PlacedNote, ...]
    rests: tuple[PlacedRest, ...]
    controller: Controller
    tempo_map: TempoMap | None  # None: free time only (a program built by hand)
    rest_angle: float = 0.0  # where the stick waits before the first note and between notes
    # The drumhead angle of the orchestra's drum (rad): the floor of the whole
    # stream, whatever strokes the score plays (−inf: the orchestra has no head).
    head: float = -math.inf
    # The files it was compiled from: the score (``source``), then every orchestra
    # file it used, in include order (for the build manifest's sha256 sums).
    sources: tuple[str, ...] = ()
    # The score's dynamics marks and hairpins (drumc.solve turns them into strokes).
    dynamics: tuple[DynamicMark, ...] = ()
    # A kit orchestra's arms and drums (None: one stick, the legacy pipeline), how the
    # score sticks, and — for one arm's program split from a kit — that arm's name.
    kit: Kit | None = None
    sticking: Sticking = "written"
    arm: str | None = None
    # Whether the score counts in bars and beats (a tempo, meter or bar:beat in it):
    # then messages give times as bar:beat from bar 1 on.
    metric: bool = False
    # A metric score without an origin line: bar 1 moves later by the room its first
    # drops need (drumc.preroll), instead of their starting before the stream.
    pre_roll: bool = False
    # The names of the score's motifs (a library of them may have no notes of its own).
    motifs: tuple[str, ...] = ()

    def time_text(self, seconds: float) -> str:
        """``12:3.5`` where the score is metric (from bar 1 on), else ``1.234 s``."""
        tm = self.tempo_map
        if self.metric and tm is not None:
            beats = float(tm.beats(seconds))
            if beats >= -1e-9:
                bar, beat = tm.beats_to_bar_beat(max(beats, 0.0))
                return f"{bar}:{beat:.2f}".rstrip("0").rstrip(".")
        return f"{seconds:.3f} s"
