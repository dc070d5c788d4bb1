"""Solve: each note's dynamic → the stroke start that first hits the head at that speed.

Between placement and realization.  A note with a target first-impact speed
v (its ``dyn=``/``vel=``, the score's ``dynamics`` mark in force, times its
accent; :mod:`drumc.dynamics`) plays its stroke with ``theta0`` (and, where no
drop from rest is fast enough, ``omega0``) replaced so that the first impact
*as played* has speed v.  A time-stretch s plays the same path s times
slower, so the unstretched stroke must hit at u = v·s.

The speed of the first impact is a smooth, increasing function of the start
in the exact event-located physics (``drumc.physics.hybrid``: the integrator
the engine uses, run only until the first impact).  The solver scans the
joint range once per stroke, then finds the root:

1. θ0 in [head, min(max_angle, π/2 − 0.1)] with ω0 = 0 — a drop from rest,
   what a preparation ending at rest delivers: regula falsi on speed² from
   the scan's bracket (a drop's energy grows about linearly with its height,
   so two or three evaluations reach ``POLISH``), Brent's method as the
   fallback.  A drop depends on u alone, so every stretch of one u shares it
   (``drumc import`` chooses its stretches to share few);
2. if even the highest start is too slow, a downward throw ω0 from the
   highest start, no faster (as played) than ``THROW_SHARE`` of what the
   controller can reach from rest in one tick, min(max_speed, max_accel/rate):
   the preparation before a note ends at rest, so the stream's speed steps
   from 0 to ω0 between two samples (4.5 rad/s on the RDP's controller);
   Brent's method (``scipy.optimize.brentq``), kept per stretch.

Targets are rounded to ``STEPS_PER_DECADE`` steps per decade (0.23 % apart,
so at most 0.12 % off; the MIDI preview resolves 63 per decade) so a hairpin
over many notes shares solutions.  Each solution is checked on the full,
restored stroke (the one realize plays, through the stroke cache) to lie
within ``ACCURACY`` of the unrounded target, and is cached on disk like the
strokes (keyed by the engine's fingerprint and the spec's repr).  The solved
note is just another note: its new stroke is realized, transformed and
anchored the usual way.

An ornament (a stroke ``drumc design`` made: flam, drag, double, buzz) is not
solved by its start, which would move every hit of it: a note of one with a
level, or with targets of its own (``spacing=``, ``grace=``, ``bounces=``,
``over=``), has its stroke designed again with the level as its main hit's
target (:mod:`drumc.ornament`).

On a kit the arms are chosen first (``drumc.sticking.assign``), and each note
is solved for the stick of the arm that plays it and the drum at its height
under that arm (``drumc.kit.for_arm``), within that arm's controller.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
from dataclasses import dataclass

import numpy as np

from . import forks, library, ornament
from .cache import engine_fingerprint, load_json, store_json
from .controller import Controller
from .dynamics import DynamicsMap, Target, VelocityCurve
from .errors import DrumcError, SourceError, raise_collected
from .kit import for_arm
from .physics import engine
from .physics.bounce import make_rhs_factory
from .physics.engine import ENGINE_VERSION
from .physics.hybrid import Contact, HybridIntegrator
from .physics.scalar import segment_edges
from .physics.spec import BounceStroke, StrokeSpec
from .program import PlacedNote, Program
from .realize import at_rate
from .sticking import assign

SOLVE_VERSION = "2"
STEPS_PER_DECADE = 1000  # target rounding: 10^(1/1000) = 1.0023 per step
ACCURACY = 0.01  # relative: the first impact as played vs the target
GRID = 16  # starts scanned per stroke for the reachable range and a bracket
THETA_CEILING = math.pi / 2 - 0.1  # rad: past π/2 gravity pulls the stick backwards
HEAD_GAP = 1e-6  # rad above the head: the lowest start that still drops
XTOL = 1e-13  # rad (or rad/s): Brent's tolerance on the start
POLISH = 1e-9  # relative: a drop's first impact this close to the target is solved
MAX_POLISH = 8  # regula falsi steps before Brent's method takes over
EDGE_TOL = 1e-4  # rad: how closely the highest start that lands in time is found
THROW_SHARE = 0.9  # of the speed one tick of max_accel gives: margin for gravity's pull


@dataclass(frozen=True, slots=True)
class Bounds:
    """Where a stroke may start: θ0 in [theta_lo, theta_hi] rad, a throw up to omega_max."""

    theta_lo: float
    theta_hi: float
    omega_max: float


def solve(program: Program) -> Program:
    """``program`` with every note that has a dynamic playing its solved stroke.

    All unreachable targets are reported together, each at its note.
    """
    if not program.dynamics and not any(n.dynamic or n.ornament for n in program.notes):
        return program
    if program.kit is not None:
        program = assign(program, library.simulate)
    solver = _Solver(program)
    solver.prefetch(program.notes)
    notes, errors = [], []
    for note in program.notes:
        try:
            notes.append(solver.note(note))
        except DrumcError as error:
            errors.append(_at_note(error, note))
    raise_collected(errors)
    return dataclasses.replace(program, notes=tuple(notes))


def first_impact(spec: BounceStroke) -> tuple[float, float] | None:
    """(time s, speed rad/s) of ``spec``'s first impact in free flight, or None if it
    never lands: the engine's own hybrid integrator from the stroke's start, stopped
    at the first impact.  The restore may cut in before it (see ``lands``).
    """
    floor = spec.drum.theta_max(spec.stick)
    times = np.arange(spec.length_samples) / spec.rate
    contact = Contact(floor, 1.0, spec.drum.restitution, spec.rest_threshold)
    edges = segment_edges([spec.grip, spec.gravity], 0.0, float(times[-1]))
    y0 = (spec.theta0, spec.omega0)
    integ = HybridIntegrator(make_rhs_factory(spec), edges, contact, times, y0)
    if spec.theta0 <= floor:
        integ.start_on_contact()
    integ.run(float(times[-1]), stop_after_impacts=1)
    if not integ.impact_times:
        return None
    return integ.impact_times[0], integ.impact_speeds[0]


def lands(spec: BounceStroke, hit: tuple[float, float]) -> bool:
    """Whether the full stroke keeps the free-flight first impact ``hit``.

    A restore cannot begin before ``Restore.at`` nor before the stroke's end less
    its duration; an impact before both always stays.  A later one stays only if
    the restore policy waits for it (``drumc.physics.bounce``, rule 3): the
    engine, uncached, decides.
    """
    r, end = spec.restore, (spec.length_samples - 1) / spec.rate
    if r is None or hit[0] <= min(end - r.duration, math.inf if r.at is None else r.at):
        return True
    times = engine.simulate(spec).impact_times
    return len(times) > 0 and abs(float(times[0]) - hit[0]) < 1e-6


def rounded(speed: float) -> int:
    """The target's step on the solver's grid (``STEPS_PER_DECADE`` per decade)."""
    return round(math.log10(speed) * STEPS_PER_DECADE)


class _Solver:
    def __init__(self, program: Program):
        self.program = program
        self.dmap = DynamicsMap(program.dynamics, program.tempo_map)
        self.designer = ornament.Designer()
        self.on_arm: dict[tuple, StrokeSpec] = {}  # (id(spec), arm, drum) → the arm's spec
        self.written: dict[int, StrokeSpec] = {}  # id(an arm's spec) → the orchestra's
        self.keys: dict[int, tuple[StrokeSpec, str]] = {}  # id(spec) → (spec, repr hash)
        # (id(spec), target step[, stretch]) → (solved spec, its first-impact speed)
        self.solved: dict[tuple, tuple[BounceStroke, float]] = {}
        self.scans: dict[tuple, list[tuple[float, float]]] = {}

    # ------------------------------------------------------------ targets
    def target(self, note: PlacedNote) -> Target | None:
        """What ``note`` must hit at, as played (its own level wins over the marks)."""
        dyn = note.dynamic
        target = Target(dyn.speed, dyn.label) if dyn and dyn.speed is not None else None
        target = target or self.dmap.at(note.start, note.beats)
        if dyn is None or dyn.accent == 1.0:
            return target
        if target is None:  # an accent on the stroke's own speed (an ornament's main hit)
            spec = self._bounce(note)
            if ornament.designed(spec):
                written = self.written.get(id(spec), spec)
                assert isinstance(written, BounceStroke)  # for_arm keeps the model
                own = self.designer.own(written)
                natural: float | None = own.speeds[own.main - 1]
            else:
                natural = self._speed_or_none(spec, spec.theta0, spec.omega0)
            if natural is None:
                raise SourceError(f"'{note.stroke}' never reaches the head: it has no accent")
            target = Target(natural / note.stretch, "its own speed")
        return Target(target.speed * dyn.accent, f"{target.reason} with accent")

    def note(self, note: PlacedNote) -> PlacedNote:
        """``note`` playing its solved stroke; the score's marks pass over a note they cannot
        be solved for (a preparation, a range= or a reversed note), its own dynamic cannot."""
        note = self._played(note)
        if note.ornament is not None or ornament.designed(note.spec):
            return self._ornament(note)
        problem = self._problem_of(note)
        if problem is None:
            return note
        note, spec, target, step, b = problem
        solved, played = self._solution(note, spec, target, step, b)
        self._verify(note, solved, played, target)
        return dataclasses.replace(note, spec=solved)

    # ------------------------------------------------------------ side by side
    def prefetch(self, notes) -> None:
        """Solve the distinct targets the disk cache lacks side by side (``drumc.forks``),
        each stored there with its full stroke, so the pass over the notes (which reports
        every error at its note) finds them all: each stroke's scan in a job, then the
        roots in a job per core, every child inheriting the scans."""
        problems: dict[tuple, tuple] = {}
        for note in notes:
            try:
                problem = self._problem(note)
            except DrumcError:
                continue  # the pass over the notes raises it at its note
            if problem is not None:
                problems.setdefault((id(problem[1]), problem[3]), problem)
        problems = {k: p for k, p in problems.items() if not self._on_disk(*p)}
        if len(problems) < 2:
            return  # nothing to share out
        scans = {(id(p[1]), p[4].theta_lo, p[4].theta_hi): p for p in problems.values()}
        engine.load_solvers()  # imported once here, not once in every child
        jobs = [functools.partial(self._scan, p[1], p[4]) for p in scans.values()]
        self.scans.update(zip(scans, forks.run(jobs), strict=True))
        batches = [list(problems.values())[i :: forks.cores()] for i in range(forks.cores())]
        forks.run([functools.partial(self._solve_all, batch) for batch in batches if batch])

    def _problem(self, note: PlacedNote) -> tuple | None:
        """(note, spec, target, step, bounds) of a note ``note()`` would solve; None if it
        plays its stroke as written or is an ornament."""
        note = self._played(note)
        if note.ornament is not None or ornament.designed(note.spec):
            return None
        return self._problem_of(note)

    def _problem_of(self, note: PlacedNote) -> tuple | None:
        """``_problem`` of a played note that is no ornament (its errors raised here)."""
        if note.dynamic is None and not self._solvable(note):
            return None
        target = self.target(note)
        if target is None:
            return None
        spec = self._bounce(note)
        self._check_transforms(note, target.reason)
        step = rounded(target.speed * note.stretch)
        b = self._bounds(spec, note)
        self._check_cap(note, spec, target, 10 ** (step / STEPS_PER_DECADE), b)
        return note, spec, target, step, b

    def _on_disk(self, note, spec: BounceStroke, target: Target, step: int, b: Bounds) -> bool:
        """Whether the disk cache has the solution (a drop, or a throw within ``b``)."""
        u = 10 ** (step / STEPS_PER_DECADE)
        resting = dataclasses.replace(b, omega_max=0.0)
        return self._load(spec, u, resting) is not None or self._load(spec, u, b) is not None

    def _solve_all(self, problems: list[tuple]) -> None:
        """Solve and store each problem (in a child: the disk cache carries the results)."""
        for problem in problems:
            try:
                self._solution(*problem)
            except DrumcError:
                continue  # the pass over the notes raises it at its note

    def _played(self, note: PlacedNote) -> PlacedNote:
        """A kit's note with the stroke its arm plays on its drum (one spec object per
        stroke, arm and drum, so the caches keyed by id see each once)."""
        kit = self.program.kit
        if kit is None or note.arm is None or note.drum is None:
            return note
        key = (id(note.spec), note.arm, note.drum)
        if key not in self.on_arm:
            self.on_arm[key] = for_arm(note.spec, kit, note.arm, note.drum)
            self.written[id(self.on_arm[key])] = note.spec
        return dataclasses.replace(note, spec=self.on_arm[key])

    def controller(self, note: PlacedNote) -> Controller:
        """The controller that plays ``note``: its arm's on a kit."""
        kit = self.program.kit
        if kit is None or note.arm is None:
            return self.program.controller
        return kit.arms[note.arm].controller

    def _ornament(self, note: PlacedNote) -> PlacedNote:
        """An ornament's note with its stroke designed again for its targets and level."""
        asked = note.ornament
        if asked is not None and not ornament.designed(note.spec):
            raise SourceError(
                f"'{note.stroke}' is not an ornament made by drumc design (a bounce stroke "
                f"whose stepped grip is restored after its hits), so it takes no {asked.text}",
                note.span,
                hint="play flam, drag, double or buzz, or design the stroke with drumc design",
            )
        if asked is None and note.dynamic is None and not self._solvable(note):
            return note
        target = self.target(note)
        if asked is None and target is None:
            return note
        reasons = [r for r in (asked and asked.text, target and target.reason) if r]
        self._check_transforms(note, " and ".join(reasons))
        written = self.written.get(id(note.spec), note.spec)
        if target is not None:  # on the solver's grid, so a hairpin's notes share designs
            target = Target(10 ** (rounded(target.speed) / STEPS_PER_DECADE), target.reason)
        spec = self.designer.for_note(note, written, target, self.controller(note), self.dmap.tm)
        return dataclasses.replace(note, spec=spec)

    @staticmethod
    def _solvable(note: PlacedNote) -> bool:
        return isinstance(note.spec, BounceStroke) and note.range is None and not note.reverse

    def _bounce(self, note: PlacedNote) -> BounceStroke:
        spec = note.spec
        if not isinstance(spec, BounceStroke):
            kind = type(spec).__name__
            raise SourceError(
                f"'{note.stroke}' is a {kind}, which drumc cannot solve for a dynamic: "
                "dynamics set the start of a bounce stroke (the default model)",
                note.span,
            )
        return spec

    @staticmethod
    def _check_transforms(note: PlacedNote, reason: str) -> None:
        if note.range is not None:
            raise SourceError(
                f"{reason} and range= both set how '{note.stroke}' hits: range= rescales "
                "the solved stroke, so its first impact would miss the target",
                note.span,
                hint="leave out range= (the dynamic chooses the height), or the dynamic",
            )
        if note.reverse:
            raise SourceError(
                f"a reversed '{note.stroke}' cannot take {reason}: played backwards its "
                "first impact is the stroke's last bounce, which its start does not control",
                note.span,
                hint="give the dynamic to a forward stroke",
            )

    def _bounds(self, spec: BounceStroke, note: PlacedNote) -> Bounds:
        c, stretch = self.controller(note), note.stretch
        head = spec.drum.theta_max(spec.stick)
        lo = max(head, c.min_angle) + HEAD_GAP
        throw = THROW_SHARE * min(c.max_speed, c.max_accel / c.rate)
        return Bounds(lo, min(c.max_angle, THETA_CEILING), throw * stretch)

    # ------------------------------------------------------------ the solve
    def _solution(self, note, spec: BounceStroke, target: Target, step: int, b: Bounds):
        """(solved spec, first-impact speed of the full stroke, unstretched) for target step
        ``step``.  A drop from rest depends on nothing else, so every stretch shares it; a
        throw is bounded by the note's stretch and is kept per stretch."""
        drop, thrown = (id(spec), step), (id(spec), step, note.stretch)
        for key in (drop, thrown):
            if key in self.solved:
                return self.solved[key]
        u = 10 ** (step / STEPS_PER_DECADE)
        resting = dataclasses.replace(b, omega_max=0.0)
        rate = self.controller(note).rate
        for key, bounds in ((drop, resting), (thrown, b)):
            cached = self._load(spec, u, bounds, rate)
            if cached is not None:
                solved = dataclasses.replace(spec, theta0=cached[0], omega0=cached[1])
                played = cached[2] if cached[2] is not None else self._first_impact(note, solved)
                self.solved[key] = (solved, played)
                return self.solved[key]
        theta0, omega0, throws = self._root(note, spec, target, u, b)
        key, bounds = (thrown, b) if throws else (drop, resting)
        solved = dataclasses.replace(spec, theta0=theta0, omega0=omega0)
        self.solved[key] = (solved, self._first_impact(note, solved))
        self._store(spec, u, bounds, theta0, omega0, {rate: self.solved[key][1]})
        return self.solved[key]

    def _check_cap(self, note, spec: BounceStroke, target: Target, u: float, b: Bounds):
        """An impact faster than the controller's max_speed (as played) is unsafe."""
        cap = self.controller(note).max_speed * note.stretch
        if u > cap:
            scan = self._scan(spec, b)
            low = scan[0][1] if scan else math.inf
            top = scan[-1] if scan else (b.theta_hi, 0.0)
            high = min(cap, max(self._speed(spec, top[0], -b.omega_max), top[1]))
            raise _unreachable(note, target, low / note.stretch, high / note.stretch, b)

    def _root(self, note, spec: BounceStroke, target: Target, u: float, b: Bounds):
        """(θ0, ω0, whether it throws) whose first impact has speed ``u`` (unstretched),
        or the unreachable error."""
        scan = self._scan(spec, b)
        low = scan[0][1] if scan else math.inf
        if scan and low <= u <= scan[-1][1]:
            for lo, hi in zip(scan, scan[1:], strict=False):
                if lo[1] <= u <= hi[1]:
                    return self._drop(spec, u, lo, hi), 0.0, False
            return scan[0][0], 0.0, False  # a scan of one start: u is its speed
        high = scan[-1][1] if scan else 0.0
        if scan and u > high:
            from scipy.optimize import brentq  # here: most scores never throw

            top = scan[-1][0]
            high = max(high, self._speed(spec, top, -b.omega_max))
            if u <= high:
                omega = brentq(
                    lambda w: self._speed(spec, top, w) - u, -b.omega_max, 0.0, xtol=XTOL
                )
                return top, float(omega), True
        high = min(high, self.controller(note).max_speed * note.stretch)
        raise _unreachable(note, target, low / note.stretch, high / note.stretch, b)

    def _drop(self, spec: BounceStroke, u: float, lo, hi) -> float:
        """The start from rest in the scan's bracket [lo, hi] of (θ0, speed) that hits at
        ``u``, within POLISH: regula falsi on speed² (a drop's energy grows about linearly
        with its height, so the first guess is close), Illinois-damped so that it converges
        from both sides, ending in Brent's method if it has not after MAX_POLISH steps."""
        (t0, v0), (t1, v1) = lo, hi
        f0, f1 = v0 * v0 - u * u, v1 * v1 - u * u
        side = 0
        for _ in range(MAX_POLISH):
            if f0 == 0.0 or f1 == 0.0:
                return t0 if f0 == 0.0 else t1
            theta = (t0 * f1 - t1 * f0) / (f1 - f0)
            speed = self._speed(spec, theta, 0.0)
            if abs(speed - u) <= POLISH * u:
                return theta
            f = speed * speed - u * u if math.isfinite(speed) else math.inf
            if f < 0:
                t0, f0 = theta, f
                f1 = f1 / 2 if side < 0 else f1
                side = -1
            else:
                t1, f1 = theta, f
                f0 = f0 / 2 if side > 0 else f0
                side = 1
        from scipy.optimize import brentq

        return float(brentq(lambda th: self._speed(spec, th, 0.0) - u, t0, t1, xtol=XTOL))

    def _scan(self, spec: BounceStroke, b: Bounds) -> list[tuple[float, float]]:
        """(θ0, first-impact speed) from rest on a grid spaced so the speeds come out even,
        up to the highest start that still lands before the restore (found by bisection):
        the starts from the head up that are sure to land, one connected range."""
        key = (id(spec), b.theta_lo, b.theta_hi)
        if key not in self.scans:
            fractions = np.linspace(0.0, 1.0, GRID) ** 2  # speed grows like √(θ0 − head)
            scan: list[tuple[float, float]] = []
            for theta in (b.theta_lo + (b.theta_hi - b.theta_lo) * fractions).tolist():
                speed = self._speed_or_none(spec, theta, 0.0)
                if speed is None:  # a higher start falls longer: the range ends here
                    scan.extend(self._edge(spec, scan[-1][0], theta) if scan else [])
                    break
                scan.append((theta, speed))
            self.scans[key] = scan
        return self.scans[key]

    def _edge(self, spec: BounceStroke, lands: float, misses: float) -> list[tuple[float, float]]:
        """The highest start in [lands, misses] that still lands in time, within EDGE_TOL."""
        speed = self._speed(spec, lands, 0.0)
        while misses - lands > EDGE_TOL:
            mid = 0.5 * (lands + misses)
            hit = self._speed_or_none(spec, mid, 0.0)
            if hit is None:
                misses = mid
            else:
                lands, speed = mid, hit
        return [(lands, speed)]

    def _speed_or_none(self, spec: BounceStroke, theta0: float, omega0: float) -> float | None:
        """The first impact's speed from (θ0, ω0); None if it misses or the restore cuts it."""
        start = dataclasses.replace(spec, theta0=theta0, omega0=omega0)
        hit = first_impact(start)
        return hit[1] if hit is not None and lands(start, hit) else None

    def _speed(self, spec: BounceStroke, theta0: float, omega0: float) -> float:
        speed = self._speed_or_none(spec, theta0, omega0)
        return -math.inf if speed is None else speed

    def _first_impact(self, note: PlacedNote, solved: BounceStroke) -> float:
        """The first impact's speed of the full stroke as realize will play it, unstretched
        (0 if none): simulated through the stroke cache, so realize finds it there."""
        result = library.simulate(at_rate(solved, self.controller(note).rate))
        return float(result.impact_speeds[0]) if len(result.impact_speeds) else 0.0

    def _verify(self, note: PlacedNote, solved: BounceStroke, played: float, target: Target):
        """The full stroke, stretched as the note plays it, hits within ACCURACY of the
        target."""
        played /= note.stretch
        if abs(played - target.speed) > ACCURACY * target.speed:
            raise SourceError(
                f"'{note.stroke}' started at theta0 {solved.theta0:.4f} rad would hit at "
                f"{target.speed:.3g} rad/s, but its restore cuts in first: as played it hits "
                f"at {played:.3g} rad/s",
                note.span,
                hint="give the stroke a later restore, or a softer dynamic",
            )

    # ------------------------------------------------------------ disk cache
    def _key(self, spec: StrokeSpec, u: float, b: Bounds) -> str:
        """The cache key of a solution: what it depends on, spelled out."""
        known = self.keys.get(id(spec))
        if known is None or known[0] is not spec:
            digest = hashlib.sha256(repr(spec).encode("utf-8")).hexdigest()
            self.keys[id(spec)] = known = (spec, digest)
        return (
            f"drumc-solve {SOLVE_VERSION} {ENGINE_VERSION} {engine_fingerprint()} {known[1]} "
            f"{u!r} {b.theta_lo!r} {b.theta_hi!r} {b.omega_max!r}"
        )

    def _load(
        self, spec: StrokeSpec, u: float, b: Bounds, rate: int = 0
    ) -> tuple[float, float, float | None] | None:
        """(θ0, ω0, the full stroke's first-impact speed at ``rate`` or None if not
        stored) of a stored solution; None if there is none."""
        data = load_json("solve", self._key(spec, u, b))
        try:
            theta0, omega0 = float(data["theta0"]), float(data["omega0"])
            played = data.get("played", {}).get(str(rate))
            played = None if played is None else float(played)
        except (ValueError, KeyError, TypeError, AttributeError):
            return None
        inside = b.theta_lo <= theta0 <= b.theta_hi and -b.omega_max <= omega0 <= 0
        if played is not None and not (math.isfinite(played) and played >= 0):
            played = None
        return (theta0, omega0, played) if inside and math.isfinite(theta0 + omega0) else None

    def _store(self, spec, u: float, b: Bounds, theta0: float, omega0: float, played) -> None:
        """The solution, with its full stroke's first-impact speed per controller rate
        (``played``): a solve that finds it needs not load the stroke to check it."""
        entry = {
            "theta0": theta0,
            "omega0": omega0,
            "played": {str(r): v for r, v in played.items()},
        }
        store_json("solve", self._key(spec, u, b), entry)


def _unreachable(note: PlacedNote, target: Target, low: float, high: float, b: Bounds):
    curve = VelocityCurve()
    vel_lo, vel_hi = (int(v) for v in curve([max(low, 1e-12), max(high, 1e-12)]))
    stretch = f" at stretch {note.stretch:.3g}" if note.stretch != 1.0 else ""
    louder = target.speed > high
    hint = (
        "a shorter dur= or stretch= hits harder (speed scales as 1/stretch), a stroke with a "
        "firmer grip reaches further; or choose a softer dynamic"
        if louder
        else "a longer dur= or stretch= hits softer; or choose a louder dynamic"
    )
    return SourceError(
        f"{target.reason} asks '{note.stroke}'{stretch} for a first impact at "
        f"{target.speed:.3g} rad/s, but from any start within the controller's limits "
        f"(theta0 {b.theta_lo:.4f}..{b.theta_hi:.4f} rad, a throw of at most "
        f"{b.omega_max / note.stretch:.3g} rad/s) that lands before the stroke's restore, it "
        f"reaches {low:.3g}..{high:.3g} rad/s "
        f"(MIDI velocity {vel_lo}..{vel_hi})",
        note.span,
        hint=hint,
    )


def _at_note(error: DrumcError, note: PlacedNote) -> DrumcError:
    if error.span is not None or note.span is None:
        return error
    located = SourceError(f"note '{note.stroke}': {error.message}", note.span, error.hint)
    located.__cause__ = error
    return located
