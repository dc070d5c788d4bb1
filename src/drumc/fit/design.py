"""``drumc design``: the inverse of the fit — target onsets (and speeds) → a bounce stroke.

The fit (``drumc.fit.solve``) asks which parameters explain impacts that were
heard; the design asks which parameters make impacts that are wanted.  Both
search the same stroke model, the bounce of thesis Eq. 15–17 with a thumb
grip a_ext(t), within the same grip range (``drumc.fit.model.GRIP_BOUNDS``).
The design's grip is piecewise constant, so between two grip changes
θ'' = −A cos θ with A = α g + β a_ext constant, the energy ω²/2 + A sin θ is
conserved and every impact time is a quadrature (``drumc.physics.exact``).
That makes each hit a one-dimensional, monotone root-finding problem (scipy's
brentq), solved hit by hit from the start of the stroke:

* the drop (to hit 1): from θ0 at rest under a constant grip; with a target
  speed v the drop height fixes sin θ0 − sin θ_max = v²/2A, and the grip
  (A) is the root that lands the hit on time; without one the grip is off
  (gravity alone) and θ0 is the root;
* flight k (hit k−1 → hit k) leaves the head at c times the last speed, u.
  Without a target speed the grip is one constant over the flight (the hit
  then comes back at u).  With a target speed v the grip is light (A_r) on
  the way up and changes at the top of the flight to A_f = A_r·(v/u)² on the
  way down (the speed at the head is u·√(A_f/A_r), by the energy integral);
  A_r is the root that lands the hit on time.  A louder hit than the rebound
  is a harder pull on the way down, a softer one a lighter fall after a
  firmer rise.

The accelerations stay within the grip range and the controller's max_accel
(``ACCEL_SHARE`` of it, |θ''| = A |cos θ| ≤ A), and the flight below its
max_angle; a target outside that is a DesignError naming the range it can
have.  The solved stroke is then simulated by the engine (DOP853 with
event-located impacts, independent of the quadratures) and every hit is
checked against its target: within 1 ms and 2 % (``TIME_TOLERANCE``,
``SPEED_TOLERANCE``; in practice well under a microsecond).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..controller import Controller
from ..errors import DrumcError
from ..limits import MAX_ACCEL
from ..physics.engine import simulate
from ..physics.exact import exact_impacts, transit
from ..physics.profiles import Constant, Curve
from ..physics.spec import DEFAULT_RATE, BounceStroke, Restore, StrokeResult
from ..physics.stick import MINIBALL, SNARE, STANDARD_GRAVITY, Drum, Stick
from .model import GRIP_BOUNDS

TIME_TOLERANCE = 1e-3  # s: a designed hit lands this close to its target, or the design fails
SPEED_TOLERANCE = 0.02  # relative: ... and this close to its target speed
ACCEL_SHARE = 0.8  # of the controller's max_accel: headroom for the sampled stream's steps
RESTORE = Restore(target=0.0, duration=0.3)  # after the last hit, as the library's `single`
TAIL_S = 0.35  # s of stroke after the last hit: the rebound and the restore
ROOT_XTOL = 1e-13
MAX_TARGETS = 1000  # hits in one designed stroke (a long buzz has tens)


class DesignError(DrumcError):
    """Targets the stroke cannot reach; the message names the range it can."""


@dataclass(frozen=True)
class Target:
    """One wanted hit: ``time`` s after the stroke begins, ``speed`` rad/s or None (free)."""

    time: float
    speed: float | None = None


@dataclass(frozen=True)
class DesignSetup:
    """The stick, the drum and the limits the design stays within."""

    stick: Stick = MINIBALL
    drum: Drum = SNARE
    gravity: float = STANDARD_GRAVITY
    omega0: float = 0.0  # rad/s at the start (the drop begins at rest by default)
    controller: Controller = field(default_factory=Controller)
    main_hit: int = 1  # the hit a note of the stroke is anchored on

    @property
    def floor(self) -> float:
        return self.drum.theta_max(self.stick)

    def accel(self, grip: float) -> float:
        """A = α g + β·grip, rad/s² (θ'' = −A cos θ)."""
        alpha, beta = self.stick.gains
        return alpha * self.gravity + beta * grip

    def grip(self, accel: float) -> float:
        alpha, beta = self.stick.gains
        return (accel - alpha * self.gravity) / beta

    @property
    def accel_range(self) -> tuple[float, float]:
        """The accelerations A a designed grip may produce."""
        hi = min(self.accel(MAX_ACCEL), ACCEL_SHARE * self.controller.max_accel)
        return self.accel(GRIP_BOUNDS[0]), hi

    @property
    def top(self) -> float:
        """sin of the highest angle a flight may reach (the joint limit, below vertical)."""
        return math.sin(min(self.controller.max_angle, 0.5 * math.pi - 1e-6))


@dataclass(frozen=True)
class Hit:
    """A designed hit: the plan (quadratures) and what the engine made of it."""

    target: Target
    planned_time: float
    planned_speed: float
    time: float = math.nan  # the engine's impact
    speed: float = math.nan

    @property
    def time_error(self) -> float:
        return self.time - self.target.time

    @property
    def speed_error(self) -> float:
        """Relative to the target speed (to the planned one where the speed was free)."""
        want = self.target.speed if self.target.speed is not None else self.planned_speed
        return self.speed / want - 1.0


@dataclass(frozen=True)
class Design:
    """A solved stroke: its spec, its hits and the grip levels it uses (m/s²)."""

    spec: BounceStroke
    hits: tuple[Hit, ...]
    main_hit: int
    result: StrokeResult = field(repr=False)

    @property
    def steps(self) -> tuple[tuple[float, float], ...]:
        """The grip's steps: (from s, grip m/s²), each held until the next."""
        assert isinstance(self.spec.grip, Curve)  # a design's grip is always a curve of steps
        return self.spec.grip.points

    @property
    def worst(self) -> tuple[float, float]:
        """The largest |time error| (s) and |speed error| (relative) over the hits."""
        return (
            max(abs(h.time_error) for h in self.hits),
            max(abs(h.speed_error) for h in self.hits),
        )


def design(targets: list[Target], setup: DesignSetup | None = None) -> Design:
    """The bounce stroke whose impacts hit ``targets`` (times increasing), checked by the engine.

    Raises DesignError for a target out of reach, naming the range it may have.
    """
    setup = DesignSetup() if setup is None else setup
    _check(targets, setup)
    theta0, drop_accel, planned = _drop(targets[0], setup)
    steps = [(0.0, setup.grip(drop_accel))]
    c = setup.drum.restitution
    for k in range(1, len(targets)):
        prev = planned[-1]
        levels, speed = _flight(k, targets[k], prev, c * prev[1], setup)
        steps += levels
        planned.append((targets[k].time, speed))
    steps.append((targets[-1].time, 0.0))  # grip off after the last hit, for the restore
    spec = build_spec(theta0, steps, len(targets), setup)
    return _checked(spec, targets, planned, setup)


def _check(targets: list[Target], setup: DesignSetup) -> None:
    if not targets:
        raise DesignError("a design needs at least one target onset")
    times = [t.time for t in targets]
    if times[0] <= 0 or any(b <= a for a, b in zip(times, times[1:], strict=False)):
        raise DesignError("target onsets must be after the stroke's start and increase strictly")
    for i, t in enumerate(targets, 1):
        if t.speed is not None and not 0 < t.speed <= setup.controller.max_speed:
            raise DesignError(
                f"the speed of hit {i} must be in (0, {setup.controller.max_speed:g}] rad/s "
                f"(the controller's max_speed), got {t.speed:g}"
            )
    if not 1 <= setup.main_hit <= len(targets):
        raise DesignError(
            f"the main hit must be one of the {len(targets)} hits (1..{len(targets)}), "
            f"got {setup.main_hit}"
        )


def _root(f, lo: float, hi: float) -> float:
    from scipy.optimize import brentq  # here: a score of cached designs loads no scipy

    return float(brentq(f, lo, hi, xtol=ROOT_XTOL, rtol=1e-14))


def _first_time(accel: float, theta0: float, setup: DesignSetup) -> float:
    times, _ = exact_impacts(accel, theta0, setup.omega0, setup.floor, setup.drum.restitution, 1)
    return float(times[0])


def _drop(target: Target, setup: DesignSetup) -> tuple[float, float, list[tuple[float, float]]]:
    """θ0, the drop's acceleration A and the planned (time, speed) of hit 1."""
    sin_floor, w0 = math.sin(setup.floor), setup.omega0
    if target.speed is None:
        accel = setup.accel(0.0)
        lo = setup.floor + 1e-9
        # The top of the flight (θ0, or above it when thrown up) stays below the joint limit.
        hi = math.asin(setup.top - max(w0, 0.0) ** 2 / (2 * accel))
        early, late = _first_time(accel, lo, setup), _first_time(accel, hi, setup)
        context = "after the stroke's start by gravity alone (a target speed lets the grip help)"
        _in_range(target.time, early, late, "hit 1 at", context)
        theta0 = _root(lambda th: _first_time(accel, th, setup) - target.time, lo, hi)
        speed = math.sqrt(w0 * w0 + 2 * accel * (math.sin(theta0) - sin_floor))
        return theta0, accel, [(target.time, speed)]
    v = target.speed
    if v <= abs(w0) and w0 < 0:
        raise DesignError(f"hit 1 at {v:g} rad/s is slower than the start's {-w0:g} rad/s down")

    def theta0_of(accel: float) -> float:
        return _drop_start(v, accel, setup)

    a_lo, a_hi = _drop_accels(v, setup)
    early = _first_time(a_hi, theta0_of(a_hi), setup)
    late = _first_time(a_lo, theta0_of(a_lo), setup)
    context = f"after the stroke's start at {v:g} rad/s"
    _in_range(target.time, early, late, "hit 1 at", context)
    accel = _root(lambda a: _first_time(a, theta0_of(a), setup) - target.time, a_lo, a_hi)
    return theta0_of(accel), accel, [(target.time, v)]


def _drop_accels(v: float, setup: DesignSetup) -> tuple[float, float]:
    """The drop accelerations A that can make hit 1 at ``v`` rad/s from a start in reach."""
    w0, sin_floor = setup.omega0, math.sin(setup.floor)
    height = (v * v - (w0 * w0 if w0 < 0 else 0.0)) / 2  # A·(sin top − sin θ_max) must exceed
    a_lo, a_hi = setup.accel_range
    a_lo = max(a_lo, height / (setup.top - sin_floor) * (1 + 1e-9))
    if a_lo >= a_hi:
        raise DesignError(f"hit 1 at {v:g} rad/s needs a start above the joint limit")
    return a_lo, a_hi


def drop_window(speed: float, setup: DesignSetup) -> tuple[float, float]:
    """(earliest, latest) s after the start that hit 1 can land at ``speed`` rad/s."""
    a_lo, a_hi = _drop_accels(speed, setup)
    early, late = (_first_time(a, _drop_start(speed, a, setup), setup) for a in (a_hi, a_lo))
    return early, late


def _drop_start(v: float, accel: float, setup: DesignSetup) -> float:
    """θ0 from which a drop under A = ``accel`` hits at ``v`` rad/s (the energy integral)."""
    w0 = setup.omega0
    return math.asin(math.sin(setup.floor) + (v * v - w0 * w0) / (2 * accel))


def _flight_times(u: float, rise: float, fall: float, setup: DesignSetup) -> tuple[float, float]:
    """(time to the top, time back to the head) of a flight leaving the head at u rad/s."""
    sin_floor = math.sin(setup.floor)
    energy = 0.5 * u * u + rise * sin_floor
    apex = math.asin(min(energy / rise, 1.0))
    up = transit(rise, energy, setup.floor, apex)
    down = up if fall == rise else transit(fall, fall * math.sin(apex), setup.floor, apex)
    return up, down


def _flight(k: int, target: Target, prev: tuple[float, float], u: float, setup: DesignSetup):
    """The grip levels [(time, grip)] of flight k and its planned speed at the head."""
    t_prev, _ = prev
    gap = target.time - t_prev
    a_lo, a_hi = setup.accel_range
    # The top of the flight stays below the joint limit: A_rise ≥ u² / 2(sin top − sin θ_max).
    a_lo = max(a_lo, u * u / (2 * (setup.top - math.sin(setup.floor))) * (1 + 1e-9))
    what = f"hit {k + 1}"
    after = f"after hit {k} (at {t_prev:.4f} s, rebounding at {u:.3g} rad/s)"
    subject = f"{what}, after hit {k} by"
    if target.speed is None:

        def total(a: float) -> float:
            return 2 * _flight_times(u, a, a, setup)[0]

        _in_range(gap, total(a_hi), total(a_lo), subject, after, _ms)
        a = _root(lambda a: total(a) - gap, a_lo, a_hi)
        return [(t_prev, setup.grip(a))], u
    ratio = (target.speed / u) ** 2  # A_fall / A_rise
    r_lo, r_hi = max(a_lo, a_lo / ratio), min(a_hi, a_hi / ratio)
    if r_lo >= r_hi:
        raise DesignError(
            f"{what} at {target.speed:g} rad/s is out of reach {after}: the grip can make "
            f"it {u * math.sqrt(a_lo / a_hi):.3g} to {u * math.sqrt(a_hi / a_lo):.3g} rad/s"
        )

    def both(a: float) -> float:
        return sum(_flight_times(u, a, ratio * a, setup))

    context = f"{after} at {target.speed:g} rad/s"
    _in_range(gap, both(r_hi), both(r_lo), subject, context, _ms)
    rise = _root(lambda a: both(a) - gap, r_lo, r_hi)
    up, _ = _flight_times(u, rise, ratio * rise, setup)
    return [(t_prev, setup.grip(rise)), (t_prev + up, setup.grip(ratio * rise))], target.speed


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.1f} ms"


def _s(seconds: float) -> str:
    return f"{seconds:.4f} s"


def _in_range(value: float, lo: float, hi: float, subject: str, context: str, fmt=_s) -> None:
    """A DesignError unless ``value`` (a time or a gap, s) is in [lo, hi], naming the range."""
    if lo <= value <= hi:
        return
    raise DesignError(
        f"{subject} {fmt(value)} is {'tighter' if value < lo else 'wider'} than the physics "
        f"allows: it can come {fmt(lo)} to {fmt(hi)} {context}",
        hint="move the onset into that range, or change the speeds (a softer hit before it "
        "or a louder one at it widens the range)",
    )


def build_spec(theta0: float, steps, hits: int, setup: DesignSetup) -> BounceStroke:
    """The stroke of a design: drop from ``theta0``, the grip's ``steps`` [(s, m/s²)], restored
    after ``hits`` impacts (a cached design is rebuilt from these)."""
    points = tuple((float(t), float(g)) for t, g in steps)
    rate = setup.controller.rate or DEFAULT_RATE
    length = int(math.ceil((points[-1][0] + TAIL_S) * rate))
    return BounceStroke(
        stick=setup.stick,
        drum=setup.drum,
        theta0=theta0,
        omega0=setup.omega0,
        grip=Curve(points, ("step",) * (len(points) - 1)),
        gravity=Constant(setup.gravity),
        length_samples=length,
        restore=Restore(RESTORE.target, RESTORE.duration, after_impacts=hits),
        rate=rate,
        main_hit=setup.main_hit,
    )


def _checked(spec: BounceStroke, targets, planned, setup: DesignSetup) -> Design:
    """Simulate ``spec`` with the engine and hold every hit to its target."""
    result = simulate(spec)
    times, speeds = result.impact_times, result.impact_speeds
    if len(times) < len(targets):
        raise DesignError(
            f"the designed stroke makes {len(times)} of the {len(targets)} hits in the engine"
        )
    hits = tuple(
        Hit(t, pt, pv, float(times[i]), float(speeds[i]))
        for i, (t, (pt, pv)) in enumerate(zip(targets, planned, strict=True))
    )
    worst_t, worst_v = Design(spec, hits, setup.main_hit, result).worst
    if worst_t > TIME_TOLERANCE or worst_v > SPEED_TOLERANCE:
        raise DesignError(
            f"the engine's hits miss the design by {worst_t * 1e3:.3g} ms and "
            f"{worst_v * 100:.3g} % (at most {TIME_TOLERANCE * 1e3:g} ms and "
            f"{SPEED_TOLERANCE * 100:g} % are allowed)"
        )
    return Design(spec, hits, setup.main_hit, result)


def even(first: float, count: int, length: float) -> list[float]:
    """``count`` onsets evenly spaced from ``first`` over ``length`` s (a buzz's bounces)."""
    return [float(t) for t in np.linspace(first, first + length, count)]
