"""``drumc stroke [NAME] -o DIR``: simulate one stroke and write its samples and impacts.

A library stroke by name, or one built from options (the defaults are the
Table 1 Mini-ball on a snare, c = 0.86); options given with a NAME override
that stroke's parameters.  The model options are the flags of the models'
rows in ``drumc.models``; profiles, presets and keywords are written as in an
orchestra and read by the same converters.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import sys
from pathlib import Path

import numpy as np

from .. import frontend, library
from ..errors import ParameterError, SourceError
from ..lang.fields import Context
from ..lang.parser import parse_value
from ..models import COMMON_FLAGS, DEFAULT_MODEL, MODELS, Flag, Model, model_of
from ..outputs import staged_files, writable_folder
from ..physics.stick import DRUM_PRESETS, STICK_PRESETS
from ..render.audio import write_wav
from ..render.plot import plot_stroke

VALUES_HELP = """PROFILE, NAME and SIDE values are written as in an orchestra and mean the same
(lang/REFERENCE.md, section 4.4); quote them for the shell. Profiles:
  150                                       a constant, in the option's unit
  'curve(0 0, 1.5s 0, 1.6s 180, 2s 20)'     breakpoints TIME VALUE, linear in between
  'curve(0s 150, step 0.5s 0)'              a shape word before a point shapes the segment
                                            that ends at it: linear, step or exp
  'pulse(period=0.4s duty=5% amp=189)'      square pulses (keys period, duty, amp, phase,
                                            start, stop)
  '20 + pulse(period=0.4s duty=5% amp=189)' terms joined by + are summed"""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "stroke",
        help="simulate one stroke -> DIR/stroke.txt, impacts.csv, stroke.wav, stroke.png",
        description="Simulate a library stroke by NAME, or one built from the options "
        "(defaults: the Table 1 Mini-ball stick on a snare, restitution 0.86). Writes "
        "DIR/stroke.txt (one angle in rad per line, 1 kHz), DIR/impacts.csv "
        "(time_s,speed_rad_s), DIR/stroke.wav (the synthesized snare) and DIR/stroke.png "
        "(angle, impacts and grip; needs the 'plot' extra).",
        epilog=VALUES_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "name",
        nargs="?",
        metavar="NAME",
        help=f"library stroke: {', '.join(frontend.rdp_strokes())}",
    )
    p.add_argument("-o", "--output", metavar="DIR", required=True, type=Path, help="output folder")
    p.add_argument("--model", choices=MODELS, help="stroke model (default: bounce, or NAME's)")
    added = _add_flags(p, COMMON_FLAGS, set())
    for model in MODELS.values():
        group = p.add_argument_group(model.title or f"{model.name} model")
        added = _add_flags(group, model.flags, added)
    g = p.add_argument_group("renderings")
    g.add_argument("--no-audio", action="store_true", help="do not write DIR/stroke.wav")
    g.add_argument("--no-plot", action="store_true", help="do not write the plot")
    g.add_argument(
        "--plot-format", choices=("png", "svg"), default="png", help="plot file type (png)"
    )
    p.set_defaults(run=run)


def _add_flags(group, flags: tuple[Flag, ...], added: set[str]) -> set[str]:
    """Add the flags not added yet (models share some, e.g. --restitution) to ``group``."""
    for flag in flags:
        if flag.name in added:
            continue
        added = added | {flag.name}
        if flag.clear:
            group.add_argument(f"--{flag.name}", action="store_true", help=flag.help)
            continue
        group.add_argument(
            f"--{flag.name}",
            type=str if flag.language else flag.type,
            action="append" if flag.repeat else "store",
            metavar=flag.metavar,
            help=flag.help,
        )
    return added


def build_spec(args: argparse.Namespace):
    """The stroke spec the options describe."""
    base = _base(args)
    model = model_of(base)
    given = _given(args)
    names = {flag.name for flag in model.flags}
    for name in given:
        if name not in names:
            raise ParameterError(f"--{name} does not apply to the {model.name} model")
    changes: dict = {}
    parts: dict[str, dict] = {}
    rate = args.rate or base.rate
    for flag in model.flags:
        if flag.name in given:
            value = _value(flag, given[flag.name], model, rate)
            _apply(flag, value, changes, parts)
    for field, values in parts.items():
        changes[field] = _with_parts(base, model, field, values, changes, given)
    return dataclasses.replace(base, **changes)


def _given(args: argparse.Namespace) -> dict:
    """{flag name: its raw value} for every model flag on the command line."""
    flags = [*COMMON_FLAGS, *(flag for model in MODELS.values() for flag in model.flags)]
    given = {}
    for flag in flags:
        value = getattr(args, flag.name.replace("-", "_"), None)
        if value is not None and value is not False:
            given[flag.name] = value
    return given


def _value(flag: Flag, raw, model: Model, rate: int):
    if flag.clear:
        return None
    if flag.repeat:
        return tuple(raw)
    if flag.language:
        return _from_text(flag, raw, model, rate)
    return raw


def _from_text(flag: Flag, text: str, model: Model, rate: int):
    """``text`` read as the value of the field's key in a stroke line of the orchestra."""
    key = next(k for k, (attr, _) in model.fields.items() if attr == flag.field)
    ctx = Context(dict(STICK_PRESETS), dict(DRUM_PRESETS), rate=rate)
    try:
        return model.fields[key][1](parse_value(text, f"--{flag.name}"), key, ctx)
    except SourceError as error:
        raise ParameterError(f"--{flag.name} {text!r}: {error.message}", hint=error.hint) from None


def _apply(flag: Flag, value, changes: dict, parts: dict[str, dict]) -> None:
    if flag.part is None:
        changes[flag.field] = value
        return
    own = parts.setdefault(flag.field, {})
    own[flag.part] = value
    for other in flag.clears:
        own.setdefault(other, None)


def _with_parts(base, model: Model, field: str, parts: dict, changes: dict, given: dict):
    """The value of ``field`` with ``parts`` applied together (a stick is valid as a whole)."""
    cleared = [f for f in model.flags if f.clear and f.field == field and f.name in given]
    if cleared:
        other = next(f for f in model.flags if f.field == field and f.part and f.name in given)
        raise ParameterError(f"--{cleared[0].name} cannot be combined with --{other.name}")
    current = changes.get(field, getattr(base, field))
    if current is None:  # e.g. a stroke without a restore: start from the model's default
        current = getattr(model.spec(), field)
    return dataclasses.replace(current, **parts)


def _base(args):
    if args.name is None:
        return MODELS[args.model or DEFAULT_MODEL].spec()
    base = frontend.stroke(args.name)
    if args.model and MODELS[args.model].spec is not type(base):
        raise ParameterError(
            f"stroke {args.name!r} uses the {model_of(base).name} model, not {args.model}"
        )
    return base


def run(args: argparse.Namespace) -> int:
    writable_folder(args.output)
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
