"""The stroke-model registry: one row per model, read by every stage that needs one.

A row (:class:`Model`) tells

1. the engine (``drumc.physics.engine.simulate``) how to validate and simulate
   a spec of its class;
2. the orchestra language which keys a ``stroke NAME model=NAME …`` line (or a
   per-note override) may set, and how each value converts;
3. ``drumc stroke`` which command-line flags set the spec's fields;
4. the transforms the restitution of the stroke's drumhead: a reversed impact
   arrives at the speed the stick left the head with, c times the original.

A model's spec class must be

1. a frozen, hashable dataclass whose ``repr`` spells every parameter (it keys
   the disk cache, ``drumc.cache``);
2. with the fields ``length_samples`` (int) and ``rate`` (int, Hz), so a note's
   length is known before it is simulated;
3. constructible without arguments (the defaults of ``drumc stroke --model NAME``).

Its ``simulate(spec)`` returns a ``StrokeResult`` of ``length_samples``
samples; it may record ``info["rebound_speeds"]``, else the transforms take
them as c times the impact speeds.  Adding a model is its module (spec class,
simulate, validate) plus one ``register(Model(...))`` row; the rows of the
three thesis models are below.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from .errors import ParameterError
from .lang import fields as f
from .limits import MAX_ACCEL, MAX_DAMPING, MAX_STIFFNESS
from .physics import bounce, oscillator
from .physics.restore import simulate_sigmoid
from .physics.spec import BounceStroke, OscillatorStroke, SigmoidStroke, StrokeResult
from .physics.stick import DRUM_PRESETS, STICK_PRESETS
from .physics.validate import check_common

Converter = Callable  # (ast value, key, fields.Context) -> the field's value, or a SourceError


@dataclass(frozen=True, slots=True)
class Flag:
    """A ``drumc stroke`` option ``--NAME`` that sets the spec's ``field``.

    ``type`` converts the option's text (argparse); with ``language`` the text
    is a value in the orchestra language instead, converted like the field's
    key in a stroke line (profiles, preset names, keywords: one syntax for both).
    With ``part`` the flag sets that attribute of the field's value
    (``--pivot``: ``stick.pivot``), and the parts given are applied together;
    ``clears`` are parts reset to None unless given too.  A ``clear`` flag sets
    the field to None (``--no-restore``).
    """

    name: str
    field: str
    help: str
    metavar: str | None = None
    type: Callable = float
    language: bool = False
    part: str | None = None
    clears: tuple[str, ...] = ()
    clear: bool = False
    repeat: bool = False  # may be given several times; the field gets a tuple


@dataclass(frozen=True, kw_only=True)
class Model:
    """One stroke model; see the module docstring for what reads each field.

    restitution: spec → c of the stroke's drumhead, or None for a model that
    never strikes.  It has no default, so a row that forgets it is refused (a
    reversed stroke would otherwise rebound with some guessed c).
    head: spec → the drumhead angle its strokes strike (rad; −inf for a spec
    without one), or None for a model that never strikes.  Also without a
    default: the stream's floor is the highest head of the orchestra's strokes.
    """

    name: str  # model=NAME in an orchestra, --model NAME
    spec: type
    simulate: Callable[..., StrokeResult]  # a validated spec → its result
    validate: Callable[..., None]  # raises ParameterError naming the parameter and its range
    restitution: Callable[..., float] | None
    head: Callable[..., float] | None
    fields: Mapping[str, tuple[str, Converter]]  # orchestra key → (spec attribute, converter)
    flags: tuple[Flag, ...] = ()
    title: str = ""  # the flags' group in ``drumc stroke --help``


MODELS: dict[str, Model] = {}
DEFAULT_MODEL = "bounce"  # of a stroke line without model= (and of drumc stroke)


def register(model: Model) -> Model:
    """Add ``model`` to the registry (a row of the same name is replaced)."""
    for need in ("restitution", "head"):
        if getattr(model, need) is not None and not callable(getattr(model, need)):
            raise TypeError(f"model {model.name!r}: {need} must be a function or None")
    attrs = {attr for attr, _ in model.fields.values()}
    shared = {f.name: f for row in MODELS.values() if row.name != model.name for f in row.flags}
    for flag in model.flags:
        if flag.language and flag.field not in attrs:
            raise ValueError(
                f"model {model.name!r}: --{flag.name} is read like a stroke line's value, "
                f"but no field of the model sets {flag.field!r}"
            )
        if flag.name in shared and _parsing(shared[flag.name]) != _parsing(flag):
            raise ValueError(f"model {model.name!r}: --{flag.name} is read otherwise elsewhere")
    MODELS[model.name] = model
    return model


def _parsing(flag: Flag) -> tuple:
    """How the command line reads a flag: models sharing a flag must agree on it."""
    return flag.type, flag.language, flag.repeat, flag.clear


def drumhead(spec) -> float:
    """The drumhead angle ``spec``'s strokes strike, rad (−inf if none)."""
    head = model_of(spec).head
    return -math.inf if head is None else head(spec)


def model_of(spec) -> Model:
    """The row of ``spec``'s class."""
    for model in MODELS.values():
        if type(spec) is model.spec:
            return model
    raise ParameterError(f"not a stroke specification: {type(spec).__name__}")


# Every spec has a length and a rate (contract item 2).
COMMON_FIELDS = {"length": ("length_samples", f.samples), "rate": ("rate", f.rate)}
COMMON_FLAGS = (
    Flag("length", "length_samples", "stroke length in samples", "SAMPLES", int),
    Flag("rate", "rate", "sample rate (default 1000)", "HZ", int),
)
_ACCEL = f.profile("accel", -MAX_ACCEL, MAX_ACCEL)


def _hit(text: str) -> tuple[float, float]:
    try:
        t, amp = text.split(":")
        return float(t), float(amp)
    except ValueError:
        # argparse prints an ArgumentTypeError's own message
        raise argparse.ArgumentTypeError(f"a hit is T:AMP, e.g. 0.5:-3, got {text!r}") from None


def _names(presets) -> str:
    return ", ".join(presets)


def _restore_flags() -> tuple[Flag, ...]:
    return (
        Flag("restore-target", "restore", "angle to restore to", "RAD", part="target"),
        Flag("restore-duration", "restore", "restore time (0.5)", "S", part="duration"),
        Flag(
            "restore-at",
            "restore",
            "start restoring at this time (a fast-rising stick first slows: docs/physics.md)",
            "S",
            part="at",
            clears=("after_impacts",),
        ),
        Flag(
            "restore-after-impacts",
            "restore",
            "start restoring after impact N, once the rebound is slow enough not to overshoot",
            "N",
            int,
            part="after_impacts",
            clears=("at",),
        ),
        Flag(
            "no-restore",
            "restore",
            "no restore: the stick stays where the physics leaves it",
            clear=True,
        ),
    )


def _geometry_flags() -> tuple[Flag, ...]:
    return (
        Flag(
            "stick",
            "stick",
            f"stick: {_names(STICK_PRESETS)} (default miniball)",
            "NAME",
            language=True,
        ),
        Flag("stick-length", "stick", "stick length L", "M", part="length"),
        Flag("pivot", "stick", "pivot distance from the tip x", "M", part="pivot"),
        Flag("com", "stick", "centre of mass from the pivot k", "M", part="com"),
        Flag("thumb", "stick", "thumb contact from the pivot k'", "M", part="thumb"),
        Flag("mass", "stick", "stick mass m", "KG", part="mass"),
        Flag(
            "drum", "drum", f"drum: {_names(DRUM_PRESETS)} (default snare)", "NAME", language=True
        ),
        Flag("drum-height", "drum", "pivot height above the head h", "M", part="height"),
        Flag(
            "restitution",
            "drum",
            "coefficient of restitution c in (0, 1] (default 0.86)",
            "C",
            part="restitution",
        ),
    )


_REST_THRESHOLD = Flag(
    "rest-threshold",
    "rest_threshold",
    "rebounds slower than this end in resting contact (default 0.05)",
    "RAD_PER_S",
)

BOUNCE = register(
    Model(
        name="bounce",
        title="bounce model (thesis Eq. 15-17)",
        spec=BounceStroke,
        simulate=bounce.simulate_bounce,
        validate=bounce.validate,
        restitution=lambda spec: spec.drum.restitution,
        head=lambda spec: spec.drum.theta_max(spec.stick),
        fields={
            "stick": ("stick", f.named("sticks", "stick")),
            "drum": ("drum", f.named("drums", "drum")),
            "theta0": ("theta0", f.scalar("angle")),
            "omega0": ("omega0", f.scalar("speed")),
            "grip": ("grip", _ACCEL),
            "gravity": ("gravity", _ACCEL),
            "restore": ("restore", f.restore),
            "rest_threshold": ("rest_threshold", f.scalar("speed")),
            "main_hit": ("main_hit", f.whole),
            **COMMON_FIELDS,
        },
        flags=(
            *COMMON_FLAGS,
            Flag("theta0", "theta0", "initial angle (default 0)", "RAD"),
            Flag("omega0", "omega0", "initial angular velocity", "RAD_PER_S"),
            Flag(
                "grip",
                "grip",
                "thumb acceleration a_ext(t) in m/s² (default 0)",
                "PROFILE",
                language=True,
            ),
            Flag(
                "gravity", "gravity", "gravity g(t) in m/s² (default 9.8)", "PROFILE", language=True
            ),
            _REST_THRESHOLD,
            *_geometry_flags(),
            *_restore_flags(),
        ),
    )
)

OSCILLATOR = register(
    Model(
        name="oscillator",
        title="oscillator model (thesis Chapter 3)",
        spec=OscillatorStroke,
        simulate=oscillator.simulate_oscillator,
        validate=oscillator.validate,
        restitution=lambda spec: spec.restitution,
        head=oscillator.drumhead,
        fields={
            "stiffness": ("stiffness", f.profile("number", 0.0, MAX_STIFFNESS)),
            "damping": ("damping", f.profile("number", 0.0, MAX_DAMPING)),
            "traversal": ("traversal", f.scalar("time")),
            "mass": ("mass", f.scalar("number")),
            "equilibrium": ("equilibrium", f.scalar("angle")),
            "y0": ("y0", f.scalar("angle")),
            "v0": ("v0", f.scalar("speed")),
            "hits": ("hits", f.hits),
            "hit_duration": ("hit_duration", f.scalar("time")),
            "constraint": ("constraint", f.optional_angle),
            "restitution": ("restitution", f.scalar("fraction")),
            "constraint_side": ("constraint_side", f.choice(("upper", "lower"))),
            "rest_threshold": ("rest_threshold", f.scalar("speed")),
            **COMMON_FIELDS,
        },
        flags=(
            *COMMON_FLAGS,
            Flag(
                "stiffness",
                "stiffness",
                "k over normalised time u in [0, 1] (default 400)",
                "PROFILE",
                language=True,
            ),
            Flag(
                "damping",
                "damping",
                "d over normalised time u (default 2)",
                "PROFILE",
                language=True,
            ),
            Flag("traversal", "traversal", "time to traverse u = 0..1", "S"),
            Flag("osc-mass", "mass", "oscillator mass (default 1)", "M"),
            Flag("equilibrium", "equilibrium", "rest reference (default 0)", "Y"),
            Flag("y0", "y0", "initial displacement", "Y"),
            Flag("v0", "v0", "initial velocity", "V"),
            Flag(
                "hit",
                "hits",
                "hit message at T s moving the reference to AMP (repeatable)",
                "T:AMP",
                _hit,
                repeat=True,
            ),
            Flag("hit-duration", "hit_duration", "hit length (default 0.02)", "S"),
            Flag("constraint", "constraint", "displacement constraint", "Y"),
            Flag(
                "constraint-side",
                "constraint_side",
                "upper: y <= constraint (default); lower: y >= constraint",
                "SIDE",
                language=True,
            ),
            Flag("restitution", "restitution", "rebound at the constraint (default 0.4)", "C"),
            _REST_THRESHOLD,
        ),
    )
)

SIGMOID = register(
    Model(
        name="sigmoid",
        title="sigmoid (preparation) model",
        spec=SigmoidStroke,
        simulate=simulate_sigmoid,
        validate=check_common,
        restitution=None,  # a preparation never touches the head
        head=None,
        fields={
            "start": ("start", f.scalar("angle")),
            "end": ("end", f.scalar("angle")),
            **COMMON_FIELDS,
        },
        flags=(
            *COMMON_FLAGS,
            Flag("start", "start", "start angle", "RAD"),
            Flag("end", "end", "end angle", "RAD"),
        ),
    )
)
