"""Ornaments: a note's targets → its stroke designed again by ``drumc design``.

A stroke is an *ornament* when it has the shape ``drumc design`` gives it
(``drumc.fit.design``): a bounce stroke under constant gravity (dropped from
rest, or from the ``--omega0`` it was designed with), its grip a curve of
steps, restored after its N ≥ 2 hits — the library's flam, drag, double and
buzz.  Its hits are read back from the engine (times and speeds), and so is
how each was designed: a flight under one grip level comes back at its
rebound speed (a free hit), one whose grip steps at the top of the flight
had a target speed.

A note of an ornament may ask (lang/REFERENCE.md §5.10), each optionally:

- ``spacing=``: every gap between two consecutive hits;
- ``over=``: the hits from the main one on share this length evenly, as a
  drummer counts a roll (9 bounces over a quarter beat are a ninth apart);
- ``bounces=``: how many hits from the main one on (a hit added follows the
  stroke's last: a free rebound, or its ratio to the main hit);
- ``grace=LEVEL``: the speed of every hit before the main one;
- its main level: the note's ``dyn=``/``vel=``, else the score's ``dynamics``
  mark or hairpin in force, times ``accent`` (``drumc.solve`` decides it).  A
  later hit with a target keeps its ratio to the main one (a diddle's two hits
  stay equal), a free one stays free.

What is not asked keeps the stroke's own.  The first hit lands when the
stroke's own did, or, where a drop cannot hit that soon or that late at its new
speed, at the nearest time it can.  The stroke is then designed from those
targets (every hit within 1 ms and 2 %, checked by the engine) and keeps the
note's placed length whenever its last hit and restore fit in it, so the notes
after it stay where placement put them.  A stretch s (``dur=``, ``stretch=``)
plays a stroke s times slower, so the design aims at hits s times closer and s
times faster, under a controller s times faster and s² times more forceful:
as played, the hits land on the targets within the controller's real limits.
Designs are cached on disk like the dynamics' solutions
($DRUMC_CACHE_DIR/ornament/).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from . import library
from .cache import cache_dir, engine_fingerprint
from .controller import Controller
from .dynamics import Target as DynTarget
from .errors import ParameterError, SourceError
from .fit.design import (
    RESTORE,
    SPEED_TOLERANCE,
    TIME_TOLERANCE,
    DesignError,
    DesignSetup,
    Target,
    build_spec,
    design,
    drop_window,
)
from .outputs import atomic_write
from .physics.engine import ENGINE_VERSION
from .physics.profiles import Constant, Curve
from .physics.spec import BounceStroke, StrokeSpec
from .program import Ornament, PlacedNote
from .timing import TempoMap

ORNAMENT_VERSION = "1"
STEP_TOL = 1e-5  # s: a grip step this far inside a flight marks a target speed
FIT_MARGIN = 0.01  # s left after the last hit's restore when the note keeps its length
WINDOW_SHARE = 0.02  # a clipped first hit stays this share of its window inside it


@dataclass(frozen=True, slots=True)
class Asked:
    """A note's :class:`~drumc.program.Ornament` with its durations in seconds at the note."""

    spacing: float | None
    grace: float | None
    bounces: int | None
    over: float | None


@dataclass(frozen=True, slots=True)
class Shape:
    """An ornament's own hits: times s and speeds rad/s (the engine's), which were free
    rebounds, and its main hit (1-based)."""

    times: tuple[float, ...]
    speeds: tuple[float, ...]
    free: tuple[bool, ...]
    main: int


def designed(spec: StrokeSpec) -> bool:
    """Whether ``spec`` has the shape of a designed ornament (see the module doc)."""
    if not isinstance(spec, BounceStroke):
        return False
    r, grip = spec.restore, spec.grip
    return (
        isinstance(grip, Curve)
        and set(grip.shapes) == {"step"}
        and isinstance(spec.gravity, Constant)
        and r is not None
        and r.after_impacts is not None
        and r.after_impacts >= 2
    )


def shape(spec: BounceStroke) -> Shape:
    """The hits of a designed ornament, from the engine (through the stroke cache)."""
    assert spec.restore is not None and spec.restore.after_impacts is not None
    assert isinstance(spec.grip, Curve)
    count = spec.restore.after_impacts
    result = library.simulate(spec)
    times = tuple(float(t) for t in result.impact_times[:count])
    if len(times) < count:
        raise ParameterError(f"the stroke makes {len(times)} of the {count} hits it restores after")
    steps = [t for t, _ in spec.grip.points]
    free = [False] + [
        not any(a + STEP_TOL < s < b - STEP_TOL for s in steps) for a, b in pairwise(times)
    ]
    speeds = tuple(float(v) for v in result.impact_speeds[:count])
    return Shape(times, speeds, tuple(free), min(spec.main_hit, count))


def plan(
    own: Shape, ask: Asked, main_speed: float | None, stretch: float
) -> tuple[list[float], list[float | None]]:
    """(gaps between consecutive hits s, speeds rad/s or None for free), unstretched."""
    m = own.main
    gaps = [b - a for a, b in pairwise(own.times)]
    ratio = [
        None if f else v / own.speeds[m - 1] for f, v in zip(own.free, own.speeds, strict=True)
    ]
    after = len(own.times) - m if ask.bounces is None else ask.bounces - 1
    placed = ask.spacing is not None or ask.over is not None
    if after > len(own.times) - m and m == len(own.times) and not placed:
        raise ParameterError(
            "it has no hit after its main one to copy: bounces= needs spacing= or over= "
            "to place the hits it adds"
        )
    while len(gaps) < m - 1 + after:
        gaps.append(gaps[-1] if len(gaps) >= m else math.nan)  # nan: set by spacing=/over=
        ratio.append(ratio[-1] if len(ratio) > m else None)
    gaps, ratio = gaps[: m - 1 + after], ratio[: m + after]
    if ask.spacing is not None:
        gaps = [ask.spacing / stretch] * len(gaps)
    if ask.over is not None:
        if after == 0:
            raise ParameterError("over= spreads the hits from the main one on: give bounces= > 1")
        gaps[m - 1 :] = [ask.over / stretch / (after + 1)] * after
    main = own.speeds[m - 1] if main_speed is None else main_speed
    graces = [
        ask.grace * stretch if ask.grace is not None else None if own.free[i] else own.speeds[i]
        for i in range(m - 1)
    ]
    later = [None if r is None else r * main for r in ratio[m:]]
    return gaps, [*graces, main, *later]


def scaled(controller: Controller, stretch: float) -> Controller:
    """The controller a stroke played ``stretch`` times slower may be designed under."""
    return dataclasses.replace(
        controller,
        max_speed=controller.max_speed * stretch,
        max_accel=controller.max_accel * stretch**2,
    )


class Designer:
    """Designs ornaments for notes, each distinct design once (in memory and on disk)."""

    def __init__(self) -> None:
        self.digests: dict[int, tuple[StrokeSpec, str]] = {}
        self.shapes: dict[int, tuple[StrokeSpec, Shape]] = {}
        # (id(spec), id(written), asks, speed, stretch, controller) → the design; keyed by
        # id, as the notes' specs outlive the solve that owns this designer
        self.asked: dict[tuple, BounceStroke] = {}

    def for_note(
        self,
        note: PlacedNote,
        written: StrokeSpec,
        main: DynTarget | None,
        controller: Controller,
        tm: TempoMap,
    ) -> BounceStroke:
        """The stroke ``note`` plays: its ornament (``written`` in the orchestra, ``note.spec``
        on the note's arm and drum) designed again for the note's targets and ``main``
        level; out of reach, a SourceError at the note naming the range it can have."""
        ornament = note.ornament or Ornament()
        assert isinstance(note.spec, BounceStroke) and isinstance(written, BounceStroke)
        seconds = _seconds_at(note, tm)
        asked = Asked(
            None if ornament.spacing is None else seconds(ornament.spacing),
            ornament.grace,
            ornament.bounces,
            None if ornament.over is None else seconds(ornament.over),
        )
        speed = None if main is None else main.speed
        key = (id(note.spec), id(written), asked, speed, note.stretch, controller)
        try:
            if key not in self.asked:  # a hairpin's notes share their (rounded) levels
                self.asked[key] = self.stroke(
                    note.spec, self.own(written), asked, speed, note.stretch, controller
                )
            return self.asked[key]
        except (DesignError, ParameterError) as error:
            stretch = f" at stretch {note.stretch:.3g}" if note.stretch != 1.0 else ""
            asks = " and ".join(r for r in (ornament.text, main and main.reason) if r)
            raise SourceError(
                f"'{note.stroke}'{stretch} with {asks} cannot be designed: {error.message}",
                note.span,
                hint=error.hint,
            ) from None

    def own(self, spec: BounceStroke) -> Shape:
        known = self.shapes.get(id(spec))
        if known is None or known[0] is not spec:
            self.shapes[id(spec)] = known = (spec, shape(spec))
        return known[1]

    def stroke(
        self,
        spec: BounceStroke,
        own: Shape,
        ask: Asked,
        main_speed: float | None,
        stretch: float,
        controller: Controller,
    ) -> BounceStroke:
        """``spec`` designed again for the targets, from its ``own`` hits where none is asked
        (speeds as played; a DesignError out of reach, naming the range)."""
        unstretched = None if main_speed is None else main_speed * stretch
        gaps, speeds = plan(own, ask, unstretched, stretch)
        assert isinstance(spec.gravity, Constant)  # designed() holds
        setup = DesignSetup(
            stick=spec.stick,
            drum=spec.drum,
            gravity=spec.gravity.value,
            omega0=spec.omega0,
            controller=scaled(controller, stretch),
            main_hit=own.main,
        )
        first = _first_time(own.times[0], speeds[0], setup)
        times = first + np.concatenate([[0.0], np.cumsum(gaps)])
        targets = [Target(float(t), v) for t, v in zip(times, speeds, strict=True)]
        length = self._length(spec, targets[-1].time, controller.rate)
        key = self._key(spec, targets, setup, length)
        cached = self._load(key, len(targets), setup, length)
        return cached or self._design(key, targets, setup, length)

    @staticmethod
    def _length(spec: BounceStroke, last: float, rate: int) -> int | None:
        """The note's own length in samples at ``rate`` if the last hit and its restore
        fit in it, else None (the design's own length)."""
        samples = round(spec.length_samples / spec.rate * rate)
        return samples if last + RESTORE.duration + FIT_MARGIN <= samples / rate else None

    def _design(self, key: str, targets, setup: DesignSetup, length: int | None) -> BounceStroke:
        spec = design(targets, setup).spec
        if length is not None and length != spec.length_samples:
            spec = dataclasses.replace(spec, length_samples=length)
            _check(spec, targets)
        self._store(key, spec)
        return spec

    # ------------------------------------------------------------ disk cache
    def _key(self, spec: StrokeSpec, targets, setup: DesignSetup, length: int | None) -> str:
        known = self.digests.get(id(spec))
        if known is None or known[0] is not spec:
            digest = hashlib.sha256(repr(spec).encode("utf-8")).hexdigest()
            self.digests[id(spec)] = known = (spec, digest)
        text = (
            f"drumc-ornament {ORNAMENT_VERSION} {ENGINE_VERSION} {engine_fingerprint()} "
            f"{known[1]} {targets!r} {setup!r} {length!r}"
        )
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    @staticmethod
    def _load(key: str, hits: int, setup: DesignSetup, length: int | None) -> BounceStroke | None:
        try:
            with open(cache_dir() / "ornament" / f"{key}.json", encoding="utf-8") as handle:
                data = json.load(handle)
            theta0 = float(data["theta0"])
            steps = [(float(t), float(g)) for t, g in data["steps"]]
            samples = int(data["length"])
        except (OSError, ValueError, KeyError, TypeError):
            return None
        if not (math.isfinite(theta0) and steps and samples > 0):
            return None
        spec = build_spec(theta0, steps, hits, setup)
        return dataclasses.replace(spec, length_samples=samples if length is None else length)

    @staticmethod
    def _store(key: str, spec: BounceStroke) -> None:
        assert isinstance(spec.grip, Curve)
        data = {"theta0": spec.theta0, "steps": spec.grip.points, "length": spec.length_samples}
        try:
            with atomic_write(cache_dir() / "ornament" / f"{key}.json", "w") as handle:
                json.dump(data, handle)
        except OSError:
            return  # an unwritable cache is only slower


def _seconds_at(note: PlacedNote, tm: TempoMap):
    """A duration (s, or beats at the tempo where ``note`` is) in seconds."""

    def seconds(duration: tuple[str, float]) -> float:
        unit, value = duration
        if unit != "b":
            return value
        here = float(tm.beats(note.start)) if note.beats is None else note.beats
        return float(tm.seconds(here + value)) - float(tm.seconds(here))

    return seconds


def _first_time(own: float, speed: float | None, setup: DesignSetup) -> float:
    """When hit 1 lands: the stroke's own time, moved into what a drop at ``speed`` reaches."""
    if speed is None:
        return own
    early, late = drop_window(speed, setup)
    margin = WINDOW_SHARE * (late - early)
    return min(max(own, early + margin), late - margin)


def _check(spec: BounceStroke, targets: list[Target]) -> None:
    """The engine's hits of ``spec`` (the note's length) still meet the targets."""
    result = library.simulate(spec)
    times, speeds = result.impact_times, result.impact_speeds
    if len(times) < len(targets):
        raise DesignError(f"in the note's length the stroke makes {len(times)} of its hits")
    for i, t in enumerate(targets):
        off = abs(float(times[i]) - t.time)
        miss = 0.0 if t.speed is None else abs(float(speeds[i]) / t.speed - 1)
        if off > TIME_TOLERANCE or miss > SPEED_TOLERANCE:
            raise DesignError(
                f"in the note's length hit {i + 1} misses its target by {off * 1e3:.3g} ms "
                f"and {miss * 100:.3g} %"
            )
