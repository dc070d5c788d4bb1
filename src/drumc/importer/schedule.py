"""Sticking for imported hits: which arm plays each hit, and how squeezed its stroke is.

Every hit is one impact-anchored ``hit`` stroke (``orchestra/kit.orc``) with a
time stretch s.  On an arm, the stroke of a hit at t occupies, as played,
at most [t − s·L, t + s·(D − 0)] with D the stroke's length and L its longest
lead (the first impact from the highest start, dropped from rest); between
two strokes the arm needs a preparation of at most P (the minimum-jerk move
from the restore's level angle to the highest start, within the arm's
controller limits).  Two hits g apart on one arm therefore fit when both
stretches are at most (g − P)/(D + L), and a hit can be struck at all by an
arm whose previous hit is at least g_min = S_MIN·(D + L) + P before it.
The stroke's reach sets a second bound: squeezed by s it hits 1/s times
faster, so a hit of target speed v needs s ≤ REACH_SHARE·v_top/v.

Arms are chosen hit by hit in time order (at equal times the drums fewest
arms reach first): of the arms that reach the drum and are free, one that
no later hit needs before it could play again (a hit on a drum that only
that arm reaches: the ride under the right hand), one that
can play it unsqueezed, preferring the arm that struck this drum last (hands
stay on their drums), else the arm idle longest.  A hit no arm can play is
reported with its position and why.  Each hit then takes a stretch at most
its bound, chosen so that the hits of one arm on one drum share a few solved
strokes (``levels``): a stretched copy of a solved stroke hits at exactly
1/s its speed and costs no new simulation.
"""

from __future__ import annotations

import bisect
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

from .. import forks
from ..cache import engine_fingerprint, load_json, store_json
from ..dynamics import velocity_speed
from ..errors import DrumcError, raise_collected
from ..kit import Kit, for_arm
from ..physics import engine
from ..physics.engine import ENGINE_VERSION
from ..physics.spec import BounceStroke
from ..solve import SOLVE_VERSION, STEPS_PER_DECADE, THETA_CEILING, first_impact
from ..tails import rest_to_rest_seconds

S_MIN = 0.45  # the most a stroke is squeezed: its accelerations grow as 1/s² (safety)
SLACK = 1.1  # a hit may be squeezed this much more than it must, to share a solved stroke
REACH_SHARE = 0.95  # of the top start's speed: margin for the solver's grid
BISECTIONS = 10  # of the highest start that lands in time: 1.4 rad / 2^10, well within REACH_SHARE
PREP_MARGIN_S = 0.003  # sample rounding of the begins and ends, and of the anchor
REACH_VERSION = "1"  # bump when _highest_landing changes: its results are kept in the cache


@dataclass(frozen=True, slots=True)
class Placed:
    """An imported hit to schedule: when, on what, how hard; ``where`` names it in errors."""

    time: float  # s, the exact time of the MIDI note_on
    drum: str
    velocity: int
    where: str


@dataclass(frozen=True, slots=True)
class Stuck:
    arm: str
    stretch: float


@dataclass(frozen=True, slots=True)
class _Reach:
    lead: float  # s, L: the longest lead of an unstretched stroke
    top: float  # rad/s: first-impact speed from the highest start, unstretched
    prep: float  # s, P


class Scheduler:
    def __init__(self, kit: Kit, stroke: BounceStroke):
        self.kit, self.stroke = kit, stroke
        self.length = stroke.length_samples / stroke.rate
        self.reach: dict[tuple[str, str], _Reach] = {}
        self.played: frozenset[str] = frozenset()  # the drums of the hits being stuck
        self.only: dict[str, list[float]] = {}
        self.figures: dict[str, tuple[float, float]] = {}  # arm → (L, P) for ``played``

    def _reach(self, arm: str, drum: str) -> _Reach:
        if (arm, drum) not in self.reach:
            self._work_out([(arm, drum)])
        return self.reach[arm, drum]

    def _work_out(self, pairs: list[tuple[str, str]]) -> None:
        """The reach of each (arm, drum) of ``pairs``: a search of simulated drops each,
        independent of the others, so they run side by side (``drumc.forks``)."""
        tops, specs, heads = [], [], []
        for arm, drum in pairs:
            tops.append(min(self.kit.arms[arm].controller.max_angle, THETA_CEILING))
            spec = for_arm(self.stroke, self.kit, arm, drum)
            assert isinstance(spec, BounceStroke)  # for_arm keeps the model
            specs.append(spec)
            heads.append(self.kit.head(arm, drum))
        keys = [_reach_key(*job) for job in zip(specs, heads, tops, strict=True)]
        hits = [_stored_hit(key) for key in keys]
        missing = [i for i, hit in enumerate(hits) if hit is None]
        if len(missing) > 1:
            engine.load_solvers()  # imported once here, not once in every child
        jobs = [functools.partial(_highest_landing, specs[i], heads[i], tops[i]) for i in missing]
        for i, hit in zip(missing, forks.run(jobs), strict=True):
            hits[i] = hit
            store_json("reach", keys[i], list(hit))
        for (arm, drum), top, head, hit in zip(pairs, tops, heads, hits, strict=True):
            assert hit is not None
            controller = self.kit.arms[arm].controller
            prep = rest_to_rest_seconds(max(abs(top), abs(head)), controller) + PREP_MARGIN_S
            self.reach[arm, drum] = _Reach(hit[0], min(hit[1], controller.max_speed), prep)

    def _arm(self, arm: str) -> tuple[float, float]:
        """(L, P) of ``arm``: the longest lead and preparation over the drums it reaches
        that the track plays (it strikes no other)."""
        if arm not in self.figures:
            drums = self.kit.arms[arm].drums
            played = [d for d in drums if d in self.played] or drums
            reach = [self._reach(arm, d) for d in played]
            self.figures[arm] = (max(r.lead for r in reach), max(r.prep for r in reach))
        return self.figures[arm]

    def min_gap(self, arm: str) -> float:
        lead, prep = self._arm(arm)
        return S_MIN * (self.length + lead) + prep

    def full_gap(self, arm: str) -> float:
        """The gap after which the arm plays a hit unsqueezed."""
        lead, prep = self._arm(arm)
        return self.length + lead + prep

    def most_stretch(self, arm: str, drum: str, velocity: int) -> float:
        """The largest stretch at which the stroke reaches ``velocity`` on ``drum``."""
        return REACH_SHARE * self._reach(arm, drum).top / velocity_speed(velocity)

    def stick(self, hits: Sequence[Placed]) -> list[Stuck]:
        """Each hit's arm and stretch, in the order of ``hits``; unplayable hits are raised."""
        self.played, self.figures = frozenset(h.drum for h in hits), {}
        self._work_out([(a, d) for d in sorted(self.played) for a in self.kit.reaching(d)])
        self.only = {arm: [] for arm in self.kit.arms}  # arm → times of the hits only it plays
        for h in sorted(hits, key=lambda h: h.time):
            if len(self.kit.reaching(h.drum)) == 1:
                self.only[self.kit.reaching(h.drum)[0]].append(h.time)
        order = sorted(
            range(len(hits)),
            key=lambda i: (hits[i].time, len(self.kit.reaching(hits[i].drum)), hits[i].drum),
        )
        last: dict[str, tuple[float, str]] = {}  # arm → (time, drum) of its last hit
        arms: list[str] = [""] * len(hits)
        errors: list[DrumcError] = []
        for i in order:
            arm = self._choose(hits[i], last)
            if isinstance(arm, DrumcError):
                errors.append(arm)
                continue
            arms[i] = arm
            last[arm] = (hits[i].time, hits[i].drum)
        raise_collected(errors)
        return self._stretches(hits, arms)

    def _choose(self, hit: Placed, last: dict[str, tuple[float, str]]) -> str | DrumcError:
        candidates = self.kit.reaching(hit.drum)
        strong = [a for a in candidates if self.most_stretch(a, hit.drum, hit.velocity) >= S_MIN]
        if not strong:
            return self._too_loud(hit, candidates)
        free = [a for a in strong if self._gap(a, hit, last) >= self.min_gap(a)]
        if not free:
            return self._busy(hit, strong, last)
        free = [a for a in free if not self._needed_soon(a, hit)] or free
        relaxed = [a for a in free if self._gap(a, hit, last) >= self.full_gap(a)]
        same = [a for a in relaxed if last.get(a, (0.0, ""))[1] == hit.drum]
        pool = same or relaxed or free
        return max(pool, key=lambda a: self._gap(a, hit, last))  # max keeps declaration order

    def _needed_soon(self, arm: str, hit: Placed) -> bool:
        """Whether a later hit that only ``arm`` plays comes within its min_gap of ``hit``."""
        times = self.only[arm]
        k = bisect.bisect_right(times, hit.time)
        return k < len(times) and times[k] - hit.time < self.min_gap(arm)

    @staticmethod
    def _gap(arm: str, hit: Placed, last: dict[str, tuple[float, str]]) -> float:
        return hit.time - last[arm][0] if arm in last else math.inf

    def _too_loud(self, hit: Placed, candidates: tuple[str, ...]) -> DrumcError:
        best = max(candidates, key=lambda a: self._reach(a, hit.drum).top)
        fastest = self._reach(best, hit.drum).top * REACH_SHARE / S_MIN
        return DrumcError(
            f"{hit.where}: velocity {hit.velocity} on {hit.drum!r} asks for a first impact at "
            f"{velocity_speed(hit.velocity):.3g} rad/s, faster than any arm strikes it "
            f"(arm {best}: {fastest:.3g} rad/s at the shortest stroke)"
        )

    def _busy(self, hit: Placed, arms: list[str], last: dict[str, tuple[float, str]]) -> DrumcError:
        parts = []
        for a in arms:
            t, drum = last[a]
            parts.append(f"{a} struck {drum!r} {1000 * (hit.time - t):.0f} ms before")
        need = ", ".join(f"{a} {1000 * self.min_gap(a):.0f} ms" for a in arms)
        return DrumcError(
            f"{hit.where}: no arm reaches {hit.drum!r} in time: {'; '.join(parts)}, and an arm "
            f"needs at least this long between two hits ({need})",
            hint="the arms that reach this drum are all still playing; give the drum to another "
            "arm in the orchestra, or move or leave out one of the hits",
        )

    def _stretches(self, hits: Sequence[Placed], arms: list[str]) -> list[Stuck]:
        bound = self._bounds(hits, arms)
        stretch = [1.0] * len(hits)
        by_pair: dict[tuple[str, str], list[int]] = {}
        for i, hit in enumerate(hits):
            by_pair.setdefault((arms[i], hit.drum), []).append(i)
        for seq in by_pair.values():
            speeds = [velocity_speed(hits[i].velocity) for i in seq]
            for i, s in zip(seq, levels(speeds, [bound[i] for i in seq]), strict=True):
                stretch[i] = s
        return [Stuck(a, s) for a, s in zip(arms, stretch, strict=True)]

    def _bounds(self, hits: Sequence[Placed], arms: list[str]) -> list[float]:
        """Each hit's largest stretch: its reach and the gaps to its arm's neighbours."""
        by_arm: dict[str, list[int]] = {}
        for i in sorted(range(len(hits)), key=lambda i: hits[i].time):
            by_arm.setdefault(arms[i], []).append(i)
        bound = [1.0] * len(hits)
        for arm, seq in by_arm.items():
            lead, prep = self._arm(arm)
            for k, i in enumerate(seq):
                hit = hits[i]
                b = min(1.0, self.most_stretch(arm, hit.drum, hit.velocity))
                for j in (seq[k - 1] if k else None, seq[k + 1] if k + 1 < len(seq) else None):
                    if j is not None:
                        gap = abs(hit.time - hits[j].time) - prep
                        b = min(b, gap / (self.length + lead))
                bound[i] = b
        return bound


def levels(speeds: Sequence[float], bounds: Sequence[float]) -> list[float]:
    """The stretch of each hit of one arm on one drum: ``speeds`` its target (rad/s, as
    played), ``bounds`` its largest stretch (>= S_MIN).

    A hit struck at v with stretch s plays the stroke solved for the unstretched speed
    u = v·s, so hits share a solved stroke exactly when they share u.  Each hit may take
    any u in [max(S_MIN, b/SLACK)·v, b·v]; the fewest levels u that meet every such
    interval are found greedily (by right end, each new level the right end of the
    first interval not met, on the solver's grid of steps), and each hit then takes
    the highest level in its interval: it is squeezed at most SLACK more than it must.
    """
    per = STEPS_PER_DECADE  # levels in solver steps: log10(u)·per
    lows = [
        per * math.log10(v * max(S_MIN, b / SLACK)) for v, b in zip(speeds, bounds, strict=True)
    ]
    highs = [per * math.log10(v * b) for v, b in zip(speeds, bounds, strict=True)]
    chosen: list[float] = []
    for i in sorted(range(len(speeds)), key=lambda i: highs[i]):
        if not chosen or chosen[-1] < lows[i] - 1e-9:
            grid = math.floor(highs[i] + 1e-9)  # on a step: every hit there rounds to it
            chosen.append(grid if grid >= lows[i] else highs[i])
    out = []
    for v, high in zip(speeds, highs, strict=True):
        level = chosen[bisect.bisect_right(chosen, high + 1e-9) - 1]
        # Floored to the 6 decimals the score writes, so never above the hit's bound.
        out.append(math.floor(10 ** (level / per) / v * 1e6) / 1e6)
    return out


def _reach_key(spec: BounceStroke, head: float, top: float) -> str:
    return (
        f"drumc-reach {REACH_VERSION} {BISECTIONS} {SOLVE_VERSION} {ENGINE_VERSION} "
        f"{engine_fingerprint()} {spec!r} {head!r} {top!r}"
    )


def _stored_hit(key: str) -> tuple[float, float] | None:
    """A reach kept in the cache (a warm import simulates nothing, and loads no scipy)."""
    data = load_json("reach", key)
    try:
        at, speed = (float(x) for x in data)
    except (TypeError, ValueError):
        return None
    return (at, speed) if math.isfinite(at) and math.isfinite(speed) else None


def _highest_landing(spec: BounceStroke, head: float, top: float) -> tuple[float, float]:
    """(time, speed) of the first impact from the highest start at rest whose impact comes
    before the stroke's restore may begin (the solver's reachable range ends there)."""
    r = spec.restore
    latest = (spec.length_samples - 1) / spec.rate - (r.duration if r is not None else 0.0)
    hit = first_impact(replace(spec, theta0=top, omega0=0.0))
    if hit is not None and hit[0] <= latest:
        return hit
    good, bad = head + 1e-3, top  # a start just above the head lands at once
    best = first_impact(replace(spec, theta0=good, omega0=0.0))
    for _ in range(BISECTIONS):
        mid = (good + bad) / 2
        hit = first_impact(replace(spec, theta0=mid, omega0=0.0))
        if hit is not None and hit[0] <= latest:
            good, best = mid, hit
        else:
            bad = mid
    if best is None:
        raise DrumcError("the import stroke never lands on the head")
    return best
