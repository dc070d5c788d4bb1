"""Thesis Chapter 3: a PD-controlled stick read as a damped oscillator with a hard stop.

    m·y'' + d(t)·y' + k(t)·(y − r(t)) = 0

k and d are profiles over normalised time u = t / traversal (the drawn
k_p–k_d trajectory); r(t) is the equilibrium, moved to a hit message's
amplitude for ``hit_duration`` seconds after each hit.  The displacement
constraint is a one-sided contact with restitution, handled by the same
hybrid integrator as the bounce model.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from .hybrid import Contact, HybridIntegrator
from .scalar import clamped, compile_profile, segment_edges
from .spec import OscillatorStroke, StrokeResult
from .validate import check_common, check_profiles, finite


def validate(spec: OscillatorStroke) -> None:
    check_common(spec)
    check_profiles(spec, "stiffness", "damping")
    for name in ("traversal", "mass", "hit_duration", "rest_threshold"):
        if finite(name, getattr(spec, name)) <= 0:
            raise ParameterError(f"{name} must be > 0, got {getattr(spec, name):g}")
    for name in ("equilibrium", "y0", "v0"):
        finite(name, getattr(spec, name))
    for name in ("stiffness", "damping"):
        _non_negative(name, getattr(spec, name))
    if not 0 < finite("restitution", spec.restitution) <= 1:
        raise ParameterError(
            f"restitution must be in (0, 1], got {spec.restitution:g}"
            + (" (drumc takes the magnitude c)" if spec.restitution < 0 else "")
        )
    for t, amp in spec.hits:
        if finite("hit time", t) < 0:
            raise ParameterError(f"hit time must be >= 0 s, got {t:g}")
        finite("hit amplitude", amp)
    if spec.constraint_side not in ("upper", "lower"):
        raise ParameterError(
            f"constraint_side must be 'upper' or 'lower', got {spec.constraint_side!r}"
        )
    if spec.constraint is not None:
        bound, side = finite("constraint", spec.constraint), _side(spec)
        if side * (spec.y0 - bound) < 0:
            relation = "<=" if side < 0 else ">="
            raise ParameterError(f"y0 must be {relation} the constraint {bound:g}, got {spec.y0:g}")


def _non_negative(name: str, profile) -> None:
    """A PD gain below zero over u ∈ [0, 1] makes the oscillator unstable (it runs away).

    Checked on both sides of every breakpoint, where a single curve or pulse has
    its minimum (its shapes are monotone in between), plus a 0.001 grid for sums.
    """
    edges = profile.breakpoints(0.0, 1.0)
    u = np.concatenate([np.linspace(0.0, 1.0, 1001), edges, np.nextafter(edges, -np.inf)])
    values = profile(u)
    k = int(np.argmin(values))
    if values[k] < 0:
        raise ParameterError(
            f"{name} must be >= 0 over the whole trajectory (u in [0, 1]), "
            f"got {values[k]:g} at u = {u[k]:.3g}",
            hint="a negative PD gain makes the oscillator run away",
        )


def _side(spec: OscillatorStroke) -> float:
    return -1.0 if spec.constraint_side == "upper" else 1.0


def _reference(spec: OscillatorStroke):
    """r(t): the latest active hit's amplitude, else the equilibrium."""
    hits = sorted(spec.hits)
    rest, width = float(spec.equilibrium), spec.hit_duration

    def r(t: float) -> float:
        value = rest
        for start, amp in hits:
            if start > t:
                break
            if t < start + width:
                value = amp
        return value

    return r


def make_rhs_factory(spec: OscillatorStroke):
    k_u, d_u = compile_profile(spec.stiffness), compile_profile(spec.damping)
    scale, m = spec.traversal, spec.mass
    ref = _reference(spec)

    def make(lo: float, hi: float):
        k = clamped(lambda t: k_u(t / scale), lo, hi)
        d = clamped(lambda t: d_u(t / scale), lo, hi)
        r = clamped(ref, lo, hi)

        def rhs(t, y):
            return np.array([y[1], -(d(t) * y[1] + k(t) * (y[0] - r(t))) / m])

        return rhs

    return make


def drumhead(spec: OscillatorStroke) -> float:
    """The constraint when it is a floor (``constraint_side`` "lower"), else −inf."""
    if spec.constraint is None or spec.constraint_side != "lower":
        return -math.inf
    return spec.constraint


def simulate_oscillator(spec: OscillatorStroke) -> StrokeResult:
    """Simulate a valid Chapter 3 oscillator; impacts are collisions with the constraint."""
    times = np.arange(spec.length_samples) / spec.rate
    t_end = float(times[-1])
    side = _side(spec)
    bound = spec.constraint if spec.constraint is not None else -side * math.inf
    contact = Contact(bound, side, spec.restitution, spec.rest_threshold)
    edges = segment_edges([spec.stiffness, spec.damping], 0.0, t_end, scale=spec.traversal)
    hit_edges = {e for t, _ in spec.hits for e in (t, t + spec.hit_duration) if 0 < e < t_end}
    edges = sorted(set(edges) | hit_edges)
    integ = HybridIntegrator(make_rhs_factory(spec), edges, contact, times, (spec.y0, spec.v0))
    if spec.y0 == bound:
        integ.start_on_contact()
    integ.run(t_end)
    return StrokeResult(
        angles=integ.samples,
        impact_times=np.array(integ.impact_times),
        impact_speeds=np.array(integ.impact_speeds),
        grip=np.zeros(len(times)),
        spec=spec,
        floor=bound if side > 0 else -math.inf,
        rate=spec.rate,
        info={
            "model": "oscillator",
            "constraint": spec.constraint,
            "constraint_side": spec.constraint_side,
            "rebound_speeds": integ.rebound_speeds,
        },
    )
