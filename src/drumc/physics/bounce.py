"""The hybrid bounce model of thesis Chapter 4: free flight (Eq. 15), impacts (Eq. 17),
resting contact on the drumhead and the restoring sigmoid at the end of the stroke.

Restore policy, in order:

1. The switch is requested when the stick comes to rest (``Restore.at`` and
   ``Restore.after_impacts`` unset), at ``Restore.at`` seconds, or right after
   impact ``Restore.after_impacts`` (or at rest, if it rests sooner).
2. The restore must end by the last sample, so a switch is never later than
   ``t_end − duration``; a later request is brought forward to that time.
3. A restore path never goes below the drumhead.  If the stick is falling so
   fast at the switch that the path would dip below it, the switch moves to the
   next rebound (if that is still early enough), else back to the last
   rebound.  Without any rebound to use, the switch waits for the first impact
   and the restore is shortened to fit; if the stick never lands, there is no
   restore (``info["restore"] == "none"``).
4. A restore path never overshoots upward: it stays at or below max(θs, target).
   Gravity is off at the switch and the path starts without acceleration, so a
   stick still rising fast would coast far past the target (the Fig. 28 pulse
   stroke, forced to restore just after a rebound, went ~0.15 rad above it).
   Such a switch waits, following the physics, until the flight has slowed
   enough for the path to rise monotonically to the target (at the top of the
   flight at the latest); ``info["restore_requested"]`` then holds the original
   switch time.  A wait past ``t_end − WAIT_END_HOLD − duration`` shortens the
   restore so it still ends that hold before the last sample, but never below
   half its duration: if the flight has not slowed by then, the switch stays
   where it was and the path overshoots (the only case left that does;
   ``info["restore_overshoots"]`` is then True).

Together: the restore path stays within [θ_max, max(θs, target)], and the
stream is continuous in angle and speed in every case.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ..limits import ANGLE_ROUNDOFF
from .hybrid import Contact, HybridIntegrator
from .restore import dips_below, fill_restore, overshoot_margin, quintic
from .scalar import clamped, compile_profile, constant_on, segment_edges
from .spec import BounceStroke, Restore, StrokeResult
from .validate import check_common, check_profiles, finite

# s: a restore that waited (rule 4) ends at least this long before the last
# sample, so the stroke still ends on a short hold at the target (a stretched
# copy's last sample then still lands on the target exactly).
WAIT_END_HOLD = 0.01


def make_rhs_factory(spec: BounceStroke):
    """Eq. 15 as θ'' = −cos θ · (α g(t) + β a_ext(t)), one closure per segment."""
    alpha, beta = spec.stick.gains
    gravity, grip = compile_profile(spec.gravity), compile_profile(spec.grip)

    def make(lo: float, hi: float):
        g_const, a_const = constant_on(spec.gravity, lo, hi), constant_on(spec.grip, lo, hi)
        if g_const is not None and a_const is not None:
            gain = alpha * g_const + beta * a_const

            def rhs_constant(t, y):
                return np.array([y[1], -gain * math.cos(y[0])])

            return rhs_constant
        g, a = clamped(gravity, lo, hi), clamped(grip, lo, hi)

        def rhs(t, y):
            return np.array([y[1], -math.cos(y[0]) * (alpha * g(t) + beta * a(t))])

        return rhs

    return make


def validate(spec: BounceStroke) -> None:
    """Every parameter of ``spec``, each error naming it and its valid range."""
    floor = spec.drum.theta_max(spec.stick)
    check_common(spec)
    check_profiles(spec, "grip", "gravity")
    for name in ("theta0", "omega0", "rest_threshold"):
        finite(name, getattr(spec, name))
    if spec.theta0 < floor:
        raise ParameterError(
            f"theta0 must be >= the drumhead angle theta_max = {floor:.4f} rad, "
            f"got {spec.theta0:g} rad"
        )
    if spec.theta0 - floor <= ANGLE_ROUNDOFF and spec.omega0 < 0:
        raise ParameterError(
            f"the stroke starts on the drumhead (theta0 {spec.theta0:.4f} rad) moving into it "
            f"at omega0 = {spec.omega0:g} rad/s: a stick in contact with the head cannot move "
            "further down",
            hint="give omega0 >= 0, or start the stroke above the head",
        )
    if spec.rest_threshold <= 0:
        raise ParameterError(f"rest_threshold must be > 0 rad/s, got {spec.rest_threshold:g}")
    if isinstance(spec.main_hit, bool) or not isinstance(spec.main_hit, int) or spec.main_hit < 1:
        raise ParameterError(f"main_hit must be an integer >= 1, got {spec.main_hit!r}")
    if spec.restore is not None:
        _validate_restore(spec, spec.restore, floor)


def _validate_restore(spec: BounceStroke, r: Restore, floor: float) -> None:
    span = (spec.length_samples - 1) / spec.rate
    if not (math.isfinite(r.duration) and 0 < r.duration <= span):
        raise ParameterError(
            f"restore duration must be in (0, {span:g}] s (the stroke's length), "
            f"got {r.duration:g} s"
        )
    if not math.isfinite(r.target) or r.target < floor:
        raise ParameterError(
            f"restore target must be >= theta_max = {floor:.4f} rad, got {r.target:g} rad"
        )
    if r.at is not None and r.after_impacts is not None:
        raise ParameterError("restore takes either 'at' or 'after_impacts', not both")
    if r.at is not None and not (math.isfinite(r.at) and r.at >= 0):
        raise ParameterError(f"restore at must be >= 0 s, got {r.at!r}")
    if r.after_impacts is not None and (
        isinstance(r.after_impacts, bool)
        or not isinstance(r.after_impacts, int)
        or r.after_impacts < 1
    ):
        raise ParameterError(
            f"restore after_impacts must be an integer >= 1, got {r.after_impacts!r}"
        )


def simulate_bounce(spec: BounceStroke) -> StrokeResult:
    """Simulate one valid bounce stroke; see the module docstring for the restore policy."""
    floor = spec.drum.theta_max(spec.stick)
    times = np.arange(spec.length_samples) / spec.rate
    contact = Contact(floor, 1.0, spec.drum.restitution, spec.rest_threshold)
    edges = segment_edges([spec.grip, spec.gravity], 0.0, float(times[-1]))
    integ = HybridIntegrator(
        make_rhs_factory(spec), edges, contact, times, (spec.theta0, spec.omega0)
    )
    if spec.theta0 == floor:
        integ.start_on_contact()
    info: dict = {"model": "bounce"}  # StrokeResult.info: diagnostics by name
    if spec.restore is None:
        integ.run(float(times[-1]))
        info["restore"] = "none"
    else:
        info.update(_run_with_restore(integ, spec, spec.restore, floor, times))
    n_hits = len(integ.impact_times)
    info["rebound_speeds"] = integ.rebound_speeds[:n_hits]
    return StrokeResult(
        angles=integ.samples,
        impact_times=np.array(integ.impact_times),
        impact_speeds=np.array(integ.impact_speeds),
        grip=spec.grip(times),
        spec=spec,
        floor=floor,
        rate=spec.rate,
        info=info,
    )


def _run_with_restore(
    integ: HybridIntegrator, spec: BounceStroke, r: Restore, floor: float, times: np.ndarray
) -> dict:
    t_end = float(times[-1])
    t_late = t_end - r.duration
    t_req = r.at if r.at is not None else math.inf
    reason = integ.run(
        min(t_req, t_late), stop_after_impacts=r.after_impacts, stop_at_rest=r.at is None
    )
    forced = reason == "time" and t_late < t_req
    trigger = "end of stroke" if forced else {"time": "at"}.get(reason, reason)
    duration = r.duration
    _, theta, omega = integ.state()
    if dips_below(quintic(theta, omega, r.target, r.duration), floor):
        picked = _after_a_dip(integ, spec, r.duration, floor, t_late, forced)
        if picked is None:
            return {"restore": "none"}
        trigger, duration = picked
    return _settle(integ, times, duration, r.target, trigger)


def _after_a_dip(
    integ: HybridIntegrator,
    spec: BounceStroke,
    restore_s: float,
    floor: float,
    t_late: float,
    forced: bool,
) -> tuple[str, float] | None:
    """Rule 3: a rebound to switch at instead, and the restore duration; None if none.

    restore_s: the restore's own duration, s."""
    t_end = float(integ.times[-1])
    next_hit = len(integ.impact_times) + 1
    if not forced and integ.run(t_late, stop_after_impacts=next_hit) == "impacts":
        return "next rebound", restore_s
    if integ.impact_times:
        integ.restart(integ.impact_times[-1], (floor, integ.rebound_speeds[-1]))
        return "last rebound", restore_s
    if integ.run(t_end, stop_after_impacts=1) == "impacts":
        duration = t_end - integ.t
        if duration * spec.rate >= 1:
            return "first impact", duration
    return None


def _settle(
    integ: HybridIntegrator, times: np.ndarray, duration: float, target: float, trigger: str
) -> dict:
    """Rule 4: switch now, or, if the stick is rising so fast that the path would
    overshoot, once the flight has slowed enough (the top of the flight at the latest)."""
    t_s, theta, omega = integ.state()
    if overshoot_margin(theta, omega, target, duration) >= 0:
        return _switch(integ, times, t_s, theta, omega, duration, target, trigger)
    t_done = float(times[-1]) - WAIT_END_HOLD

    def clear(t, position, velocity):
        return overshoot_margin(position, velocity, target, np.minimum(duration, t_done - t))

    if integ.run(t_done - duration / 2, stop_when=clear) == "condition":
        t_w, theta_w, omega_w = integ.state()
        info = _switch(
            integ, times, t_w, theta_w, omega_w, min(duration, t_done - t_w), target, trigger
        )
        return info | {"restore_requested": t_s}
    info = _switch(integ, times, t_s, theta, omega, duration, target, trigger)
    return info | {"restore_overshoots": True}


def _switch(
    integ: HybridIntegrator,
    times: np.ndarray,
    t_s: float,
    theta: float,
    omega: float,
    duration: float,
    target: float,
    trigger: str,
) -> dict:
    """Replace everything after ``t_s`` by the restore path; drop later impacts."""
    start = int(np.searchsorted(times, t_s, side="right"))
    fill_restore(
        integ.samples, times, start, t_s, quintic(theta, omega, target, duration), duration, target
    )
    keep = int(np.searchsorted(integ.impact_times, t_s, side="right"))
    del integ.impact_times[keep:], integ.impact_speeds[keep:], integ.rebound_speeds[keep:]
    return {"restore": trigger, "restore_start": t_s, "restore_duration": duration}
