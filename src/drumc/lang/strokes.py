"""Stroke fields by model: which keys a ``stroke`` line (or a per-note override)
may set, how each value converts, and the construction of the spec.
"""

from __future__ import annotations

import dataclasses

from ..errors import DrumcError, ParameterError, SourceError, did_you_mean
from ..physics.profiles import Constant, Curve, Profile, Pulse, Sum
from ..physics.spec import BounceStroke, OscillatorStroke, SigmoidStroke
from . import ast
from . import fields as f

MODELS = {"bounce": BounceStroke, "oscillator": OscillatorStroke, "sigmoid": SigmoidStroke}

# Profile bounds: far beyond any musical stroke (the library's firmest grip is
# 189 m/s²), near where the engine's integrator starts to crawl or blow up.
MAX_ACCEL = 1e4  # m/s², grip and gravity, either sign
MAX_STIFFNESS = 1e6  # oscillator k and d: the engine also needs them >= 0
MAX_DAMPING = 1e4

# key in the language → (dataclass attribute, converter)
_COMMON = {"length": ("length_samples", f.samples), "rate": ("rate", f.rate)}
FIELDS = {
    "bounce": {
        "stick": ("stick", f.named("sticks", "stick")),
        "drum": ("drum", f.named("drums", "drum")),
        "theta0": ("theta0", f._scalar("angle")),
        "omega0": ("omega0", f._scalar("speed")),
        "grip": ("grip", f.profile("accel", -MAX_ACCEL, MAX_ACCEL)),
        "gravity": ("gravity", f.profile("accel", -MAX_ACCEL, MAX_ACCEL)),
        "restore": ("restore", f.restore),
        "rest_threshold": ("rest_threshold", f._scalar("speed")),
        **_COMMON,
    },
    "oscillator": {
        "stiffness": ("stiffness", f.profile("number", 0.0, MAX_STIFFNESS)),
        "damping": ("damping", f.profile("number", 0.0, MAX_DAMPING)),
        "traversal": ("traversal", f._scalar("time")),
        "mass": ("mass", f._scalar("number")),
        "equilibrium": ("equilibrium", f._scalar("angle")),
        "y0": ("y0", f._scalar("angle")),
        "v0": ("v0", f._scalar("speed")),
        "hits": ("hits", f.hits),
        "hit_duration": ("hit_duration", f._scalar("time")),
        "constraint": ("constraint", f.optional_angle),
        "restitution": ("restitution", f._scalar("fraction")),
        "constraint_side": ("constraint_side", f.choice(("upper", "lower"))),
        "rest_threshold": ("rest_threshold", f._scalar("speed")),
        **_COMMON,
    },
    "sigmoid": {
        "start": ("start", f._scalar("angle")),
        "end": ("end", f._scalar("angle")),
        **_COMMON,
    },
}


def model_of(spec) -> str:
    return next(name for name, cls in MODELS.items() if isinstance(spec, cls))


def convert_fields(
    model: str, args: dict, ctx: f.Context, errors: list, also_known: tuple = ()
) -> dict:
    """Convert ``args`` (key → ast.Arg) of ``model`` to dataclass attributes.

    ``rate`` goes first so that lengths in ms or s become the right sample count.
    Errors are appended to ``errors``; the fields that converted are returned.
    ``also_known``: other keys valid where the fields are written, for suggestions.
    """
    table = FIELDS[model]
    values = {}
    for key in sorted(args, key=lambda k: k != "rate"):
        arg = args[key]
        if key not in table:
            hint = did_you_mean(key, (*table, *also_known))
            errors.append(f.fail(f"a {model} stroke has no field {key!r}", arg, hint))
            continue
        if arg.value is None:
            errors.append(f.fail(f"{key} needs a value: {key}=...", arg))
            continue
        attr, conv = table[key]
        try:
            values[attr] = conv(arg.value, key, ctx)
        except DrumcError as error:
            errors.append(f.at(arg, error))
            continue
        if attr == "rate":
            ctx.rate = values[attr]
    return values


def build(model: str, values: dict, node) -> object:
    """Construct and sanity-check a spec; ParameterError → SourceError at ``node``."""
    try:
        spec = MODELS[model](**values)
        if isinstance(spec, BounceStroke):
            spec.drum.theta_max(spec.stick)
    except ParameterError as error:
        raise f.at(node, error) from None
    return spec


def override(spec, args: tuple[ast.Arg, ...], ctx: f.Context, errors: list, also_known=()):
    """A variant of ``spec`` with per-note physics overrides (dataclasses.replace)."""
    model = model_of(spec)
    ctx.rate = spec.rate
    values = convert_fields(model, {a.key: a for a in args}, ctx, errors, also_known)
    if not values:
        return spec
    try:
        return build(model, {**_values(spec), **values}, args[0])
    except SourceError as error:
        errors.append(error)
        return spec


def _values(spec) -> dict:
    return {fld.name: getattr(spec, fld.name) for fld in dataclasses.fields(spec)}


def values_of(spec) -> dict:
    """All dataclass attributes of ``spec`` (the base an inheriting stroke starts from)."""
    return _values(spec)


def scale_profile(profile: Profile, k: float, node) -> Profile:
    """``profile`` with its values multiplied by ``k`` (for family ``*_scale`` keys)."""
    if isinstance(profile, Constant):
        return Constant(profile.value * k)
    if isinstance(profile, Curve):
        return Curve(tuple((t, v * k) for t, v in profile.points), profile.shapes)
    if isinstance(profile, Pulse):
        return dataclasses.replace(profile, amplitude=profile.amplitude * k)
    if isinstance(profile, Sum):
        return Sum(tuple(scale_profile(term, k, node) for term in profile.terms))
    raise f.fail(f"cannot scale a profile of type {type(profile).__name__}", node)
