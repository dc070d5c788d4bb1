"""``drumc stroke [NAME] -o DIR``: simulate one stroke and write its samples and impacts.

A library stroke by name, or one built from options (the defaults are the
Table 1 Mini-ball on a snare, c = 0.86); options given with a NAME override
that stroke's parameters.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import sys
from pathlib import Path

import numpy as np

from .. import library
from ..errors import ParameterError
from ..outputs import staged_files
from ..physics.profile_text import PROFILE_HELP, parse_profile
from ..physics.spec import BounceStroke, OscillatorStroke, Restore, SigmoidStroke
from ..physics.stick import DRUM_PRESETS, STICK_PRESETS
from ..render.audio import write_wav
from ..render.plot import plot_stroke

MODELS = {"bounce": BounceStroke, "oscillator": OscillatorStroke, "sigmoid": SigmoidStroke}

# option dest -> spec field; a field the chosen model lacks is reported as not applying.
# Stick, drum and restore options build nested values and are handled apart.
FIELD_OPTIONS = {
    "theta0": "theta0",
    "omega0": "omega0",
    "grip": "grip",
    "gravity": "gravity",
    "rest_threshold": "rest_threshold",
    "stiffness": "stiffness",
    "damping": "damping",
    "traversal": "traversal",
    "osc_mass": "mass",
    "equilibrium": "equilibrium",
    "y0": "y0",
    "v0": "v0",
    "hit": "hits",
    "hit_duration": "hit_duration",
    "constraint": "constraint",
    "constraint_side": "constraint_side",
    "start": "start",
    "end": "end",
    "length": "length_samples",
    "rate": "rate",
}
PROFILE_OPTIONS = ("grip", "gravity", "stiffness", "damping")  # text parsed by parse_profile
STICK_OPTIONS = {
    "stick_length": "length",
    "pivot": "pivot",
    "com": "com",
    "thumb": "thumb",
    "mass": "mass",
}
RESTORE_OPTIONS = {
    "restore_target": "target",
    "restore_duration": "duration",
    "restore_at": "at",
    "restore_after_impacts": "after_impacts",
}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "stroke",
        help="simulate one stroke -> DIR/stroke.txt, impacts.csv, stroke.wav, stroke.png",
        description="Simulate a library stroke by NAME, or one built from the options "
        "(defaults: the Table 1 Mini-ball stick on a snare, restitution 0.86). Writes "
        "DIR/stroke.txt (one angle in rad per line, 1 kHz), DIR/impacts.csv "
        "(time_s,speed_rad_s), DIR/stroke.wav (the synthesized snare) and DIR/stroke.png "
        "(angle, impacts and grip; needs the 'plot' extra).",
        epilog=PROFILE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "name",
        nargs="?",
        metavar="NAME",
        help=f"library stroke: {', '.join(library.rdp_strokes())}",
    )
    p.add_argument("-o", "--output", metavar="DIR", required=True, type=Path, help="output folder")
    p.add_argument("--model", choices=MODELS, help="stroke model (default: bounce, or NAME's)")
    p.add_argument("--length", type=int, metavar="SAMPLES", help="stroke length in samples")
    p.add_argument("--rate", type=int, metavar="HZ", help="sample rate (default 1000)")
    _bounce_options(p.add_argument_group("bounce model (thesis Eq. 15-17)"))
    _restore_options(p.add_argument_group("end of stroke (bounce model)"))
    _oscillator_options(p.add_argument_group("oscillator model (thesis Chapter 3)"))
    g = p.add_argument_group("renderings")
    g.add_argument("--no-audio", action="store_true", help="do not write DIR/stroke.wav")
    g.add_argument("--no-plot", action="store_true", help="do not write the plot")
    g.add_argument(
        "--plot-format", choices=("png", "svg"), default="png", help="plot file type (png)"
    )
    g = p.add_argument_group("sigmoid (preparation) model")
    g.add_argument("--start", type=float, metavar="RAD", help="start angle")
    g.add_argument("--end", type=float, metavar="RAD", help="end angle")
    p.set_defaults(run=run)


def _bounce_options(g) -> None:
    g.add_argument("--theta0", type=float, metavar="RAD", help="initial angle (default 0)")
    g.add_argument("--omega0", type=float, metavar="RAD_PER_S", help="initial angular velocity")
    g.add_argument(
        "--grip",
        metavar="PROFILE",
        help="thumb acceleration a_ext(t) in m/s² (default 0)",
    )
    g.add_argument(
        "--gravity",
        metavar="PROFILE",
        help="gravity g(t) in m/s² (default 9.8)",
    )
    g.add_argument(
        "--restitution",
        type=float,
        metavar="C",
        help="coefficient of restitution c in (0, 1] (default 0.86)",
    )
    g.add_argument(
        "--rest-threshold",
        type=float,
        metavar="RAD_PER_S",
        help="rebounds slower than this end in resting contact (default 0.05)",
    )
    g.add_argument("--stick", choices=STICK_PRESETS, help="stick preset (default miniball)")
    g.add_argument("--stick-length", type=float, metavar="M", help="stick length L")
    g.add_argument("--pivot", type=float, metavar="M", help="pivot distance from the tip x")
    g.add_argument("--com", type=float, metavar="M", help="centre of mass from the pivot k")
    g.add_argument("--thumb", type=float, metavar="M", help="thumb contact from the pivot k'")
    g.add_argument("--mass", type=float, metavar="KG", help="stick mass m")
    g.add_argument("--drum", choices=DRUM_PRESETS, help="drum preset (default snare)")
    g.add_argument("--drum-height", type=float, metavar="M", help="pivot height above the head h")


def _restore_options(g) -> None:
    g.add_argument("--restore-target", type=float, metavar="RAD", help="angle to restore to")
    g.add_argument("--restore-duration", type=float, metavar="S", help="restore time (0.5)")
    g.add_argument(
        "--restore-at",
        type=float,
        metavar="S",
        help="start restoring at this time (a fast-rising stick first slows: docs/physics.md)",
    )
    g.add_argument(
        "--restore-after-impacts",
        type=int,
        metavar="N",
        help="start restoring after impact N, once the rebound is slow enough not to overshoot",
    )
    g.add_argument(
        "--no-restore",
        action="store_true",
        help="no restore: the stick stays wherever the physics leaves it",
    )


def _oscillator_options(g) -> None:
    g.add_argument(
        "--stiffness",
        metavar="PROFILE",
        help="k over normalised time u in [0, 1] (default 400)",
    )
    g.add_argument(
        "--damping",
        metavar="PROFILE",
        help="d over normalised time u (default 2)",
    )
    g.add_argument("--traversal", type=float, metavar="S", help="time to traverse u = 0..1")
    g.add_argument("--osc-mass", type=float, metavar="M", help="oscillator mass (default 1)")
    g.add_argument("--equilibrium", type=float, metavar="Y", help="rest reference (default 0)")
    g.add_argument("--y0", type=float, metavar="Y", help="initial displacement")
    g.add_argument("--v0", type=float, metavar="V", help="initial velocity")
    g.add_argument(
        "--hit",
        type=_hit,
        action="append",
        metavar="T:AMP",
        help="hit message at T s moving the reference to AMP (repeatable)",
    )
    g.add_argument("--hit-duration", type=float, metavar="S", help="hit length (default 0.02)")
    g.add_argument("--constraint", type=float, metavar="Y", help="displacement constraint")
    g.add_argument(
        "--constraint-side",
        choices=("upper", "lower"),
        help="upper: y <= constraint (default); lower: y >= constraint",
    )


def _hit(text: str) -> tuple[float, float]:
    try:
        t, amp = text.split(":")
        return float(t), float(amp)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a hit is T:AMP, e.g. 0.5:-3, got {text!r}") from None


def build_spec(args: argparse.Namespace):
    """The stroke spec the options describe."""
    base = _base(args)
    model = type(base)
    changes = {}
    for dest, field in FIELD_OPTIONS.items():
        value = getattr(args, dest)
        if value is None:
            continue
        if not any(f.name == field for f in dataclasses.fields(model)):
            raise ParameterError(
                f"--{dest.replace('_', '-')} does not apply to the {_model_name(model)} model"
            )
        if dest in PROFILE_OPTIONS:
            value = _profile(dest, value)
        changes[field] = tuple(value) if dest == "hit" else value
    if model is BounceStroke:
        changes.update(_bounce_parts(args, base))
    elif model is OscillatorStroke and args.restitution is not None:
        changes["restitution"] = args.restitution
        _reject_bounce_parts(args, model)
    else:
        _reject_bounce_parts(args, model)
    return dataclasses.replace(base, **changes)


def _profile(dest: str, text: str):
    """Parse a profile option here, not as an argparse type, so a bad one is one error line."""
    try:
        return parse_profile(text)
    except ParameterError as error:
        raise ParameterError(f"--{dest}: {error.message}") from None


def _model_name(model) -> str:
    return next(name for name, cls in MODELS.items() if cls is model)


def _base(args):
    if args.name is None:
        return MODELS[args.model or "bounce"]()
    base = library.stroke(args.name)
    if args.model and MODELS[args.model] is not type(base):
        raise ParameterError(
            f"stroke {args.name!r} uses the {_model_name(type(base))} model, not {args.model}"
        )
    return base


def _given(args, options: dict[str, str]) -> dict:
    """{field: value} for the options in ``options`` (dest -> field) that were given."""
    return {f: getattr(args, d) for d, f in options.items() if getattr(args, d) is not None}


def _bounce_parts(args, base: BounceStroke) -> dict:
    stick = STICK_PRESETS[args.stick] if args.stick else base.stick
    geometry = _given(args, STICK_OPTIONS)
    drum = DRUM_PRESETS[args.drum] if args.drum else base.drum
    drum_changes = {}
    if args.drum_height is not None:
        drum_changes["height"] = args.drum_height
    if args.restitution is not None:
        drum_changes["restitution"] = args.restitution
    parts = {
        "stick": dataclasses.replace(stick, **geometry),
        "drum": dataclasses.replace(drum, **drum_changes),
    }
    restore = _given(args, RESTORE_OPTIONS)
    if args.no_restore:
        if restore:
            raise ParameterError("--no-restore cannot be combined with --restore-* options")
        parts["restore"] = None
    elif restore:
        if "at" in restore:
            restore.setdefault("after_impacts", None)
        if "after_impacts" in restore:
            restore.setdefault("at", None)
        parts["restore"] = dataclasses.replace(base.restore or Restore(), **restore)
    return parts


def _reject_bounce_parts(args, model) -> None:
    names = [*STICK_OPTIONS, *RESTORE_OPTIONS, "stick", "drum", "drum_height"]
    given = [n for n in names if getattr(args, n) is not None]
    if args.no_restore:
        given.append("no_restore")
    if args.restitution is not None and model is not OscillatorStroke:
        given.append("restitution")
    if given:
        raise ParameterError(
            f"--{given[0].replace('_', '-')} does not apply to the {_model_name(model)} model"
        )


def run(args: argparse.Namespace) -> int:
    spec = build_spec(args)
    result = library.simulate(spec)
    out: Path = args.output
    plot = not args.no_plot and _can_plot()
    written = []
    with staged_files(out) as stage:
        written.append(_write_text(result, stage, out))
        written.append(_write_impacts(result, stage, out))
        if not args.no_audio:
            target = out / "stroke.wav"
            write_wav(
                stage(target), result.impact_times, result.impact_speeds, result.duration + 1.0
            )
            written.append(target)
        if plot:
            target = out / f"stroke.{args.plot_format}"
            plot_stroke(result, stage(target), title=args.name or "stroke")
            written.append(target)
    print(
        f"{len(result.angles)} samples at {result.rate} Hz, {len(result.impact_times)} impacts "
        f"-> {', '.join(str(p) for p in written)}"
    )
    return 0


def _write_text(result, stage, out: Path) -> Path:
    target = out / "stroke.txt"
    # Round-trip precision: a sample resting on the head reads back as exactly
    # theta_max, never a rounding below it.
    np.savetxt(stage(target), result.angles, fmt="%.17g")
    return target


def _write_impacts(result, stage, out: Path) -> Path:
    target = out / "impacts.csv"
    with open(stage(target), "w", encoding="utf-8") as handle:
        handle.write("time_s,speed_rad_s\n")
        for t, v in zip(result.impact_times, result.impact_speeds, strict=True):
            handle.write(f"{t:.9f},{v:.6f}\n")
    return target


def _can_plot() -> bool:
    if importlib.util.find_spec("matplotlib") is None:
        print("drumc: no plot (matplotlib missing: pip install 'drumc[plot]')", file=sys.stderr)
        return False
    return True
