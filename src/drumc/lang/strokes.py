"""Stroke lines and per-note overrides: a model's fields (from its row in
``drumc.models``) converted and built into a spec.
"""

from __future__ import annotations

import dataclasses

from ..errors import DrumcError, ParameterError, SourceError, did_you_mean
from ..models import MODELS, model_of
from ..physics.profiles import Constant, Curve, Profile, Pulse, Sum
from ..physics.spec import StrokeSpec
from . import ast
from . import fields as f


def convert_fields(
    model: str, args: dict, ctx: f.Context, errors: list, also_known: tuple = ()
) -> dict:
    """Convert ``args`` (key → ast.Arg) of ``model`` to dataclass attributes.

    ``rate`` goes first so that lengths in ms or s become the right sample count.
    Errors are appended to ``errors``; the fields that converted are returned.
    ``also_known``: other keys valid where the fields are written, for suggestions.
    """
    table = MODELS[model].fields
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


def build(model: str, values: dict, node) -> StrokeSpec:
    """Construct and sanity-check a spec; ParameterError → SourceError at ``node``."""
    try:
        return MODELS[model].spec(**values)
    except ParameterError as error:
        raise f.at(node, error) from None


def override(spec, args: tuple[ast.Arg, ...], ctx: f.Context, errors: list, also_known=()):
    """A variant of ``spec`` with per-note physics overrides (dataclasses.replace)."""
    model = model_of(spec).name
    ctx.rate = spec.rate
    values = convert_fields(model, {a.key: a for a in args}, ctx, errors, also_known)
    if not values:
        return spec
    try:
        return build(model, {**values_of(spec), **values}, args[0])
    except SourceError as error:
        errors.append(error)
        return spec


def values_of(spec) -> dict:
    """All dataclass attributes of ``spec`` (the base an inheriting stroke starts from)."""
    return {fld.name: getattr(spec, fld.name) for fld in dataclasses.fields(spec)}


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
