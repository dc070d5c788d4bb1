"""``drumc build FILE -o DIR``: compile a score and write every output.

Parses the flags and chains compile → :func:`drumc.render.publish.write_all`
→ the summary.  The outputs, their flags and the ``--set`` keys come from the
renderer registry (:mod:`drumc.render`); nothing is written unless the whole
compile passes the safety check, and then all outputs or none.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..compiler import Compilation
from ..ensemble import ArmCompilation, KitCompilation
from ..errors import ParameterError
from ..limits import MAX_AUDIO_RATE, MAX_REBUILDS, MAX_SEED, MIN_AUDIO_RATE, flag
from ..outputs import wait_freed, writable_folder
from ..render import Options, load_all
from ..render.arms import write_kit_outputs
from ..render.publish import options_help, parse_settings, score_name, select, write_all
from ..timeline import format_timeline
from .check import (
    add_slice_arguments,
    add_source_argument,
    compile_args,
    safety_lines,
    summary_line,
    warn_resolution,
)


def register(subparsers) -> None:
    outputs = load_all()
    width = max(len(name) for name in outputs)
    listing = "\n".join(f"  {r.name:<{width}}  NAME{r.suffix}: {r.help}" for r in outputs.values())
    parser = subparsers.add_parser(
        "build",
        help="compile a score and write the stream, onsets, controller files, MIDI, audio",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Compile FILE (parse, resolve, place, realize, assemble, verify) and\n"
        "write every output to DIR/NAME<suffix>, NAME being FILE's name without .drum.\n"
        "Nothing is written or replaced unless the whole build succeeds.",
        epilog=f"outputs:\n{listing}\n\n{options_help()}\n\n"
        "exit status: 0 built, 2 source, parameter or safety errors (printed to stderr).",
    )
    add_source_argument(parser)
    add_slice_arguments(parser)
    parser.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        default=".",
        help="folder for the outputs (created if missing; default: .)",
    )
    parser.add_argument(
        "--only",
        metavar="LIST",
        help=f"comma-separated outputs to write (from: {', '.join(outputs)})",
    )
    for name in outputs:
        parser.add_argument(
            f"--no-{name}",
            dest="skip",
            action="append_const",
            const=name,
            default=[],
            help=f"do not write the {name} output",
        )
    parser.add_argument(
        "--timeline",
        action="store_true",
        help="print every note's position in beats and seconds first",
    )
    parser.add_argument(
        "--seed", type=flag(int, 0, MAX_SEED), default=0, help="audio noise seed (default 0)"
    )
    parser.add_argument(
        "--audio-rate",
        type=flag(int, MIN_AUDIO_RATE, MAX_AUDIO_RATE, "Hz"),
        default=44100,
        metavar="HZ",
        help="audio sample rate (default 44100)",
    )
    parser.add_argument(
        "--audio-format",
        default="PCM_16",
        metavar="SUBTYPE",
        help="WAV subtype: PCM_16, PCM_24 or FLOAT (default PCM_16)",
    )
    parser.add_argument(
        "--no-snares",
        dest="snares",
        action="store_false",
        help="synthesize the drum with its snares off",
    )
    parser.add_argument("--sample", metavar="WAV", help="play this WAV at every impact instead")
    parser.add_argument(
        "--plant",
        metavar="FILE",
        help="plant file (TOML) for the feedforward torque channel in the CSV and .mat "
        "(default: the one the orchestra's controller names with plant=, if any)",
    )
    parser.add_argument(
        "--gains",
        metavar="FILE",
        help="gain table from `drumc tune`: adds the kp, ki, kd schedule to the CSV and .mat",
    )
    parser.add_argument(
        "--set",
        dest="options",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="pass an option to the renderers (repeatable)",
    )
    parser.add_argument(
        "--watch",
        action="store_true",
        help="stay running and rebuild on every save of FILE or an orchestra it uses, "
        "recomputing only what changed (needs the 'watch' extra; Ctrl-C stops)",
    )
    parser.add_argument(
        "--max-rebuilds",
        type=flag(int, 1, MAX_REBUILDS),
        metavar="N",
        help="with --watch: stop after N rebuilds (for scripts and tests)",
    )
    parser.set_defaults(run=run)


def renderer_options(args) -> Options:
    """The audio flags by their option keys, then every ``--set KEY=VALUE``."""
    options: Options = {
        "seed": args.seed,
        "audio_rate": args.audio_rate,
        "audio_format": args.audio_format,
        "snares": args.snares,
        "progress": sys.stderr.isatty(),
    }
    if args.sample:
        options["sample"] = args.sample
    options.update(parse_settings(args.options))
    return options


def run(args) -> int:
    writable_folder(args.output)
    only = [n.strip() for n in args.only.split(",") if n.strip()] if args.only else None
    chosen, missing = select(only, args.skip)
    for r in missing:
        print(
            f"drumc: no {r.name} output (needs the '{r.extra}' extra: "
            f"pip install 'drumc[{r.extra}]')",
            file=sys.stderr,
        )
    options = renderer_options(args)
    if args.watch:
        from ..watch import watch  # only a watch session pays for watchfiles

        return watch(args, chosen, options)
    if args.max_rebuilds is not None:
        raise ParameterError("--max-rebuilds needs --watch")
    compilation = compile_args(args)
    if args.timeline:
        print(format_timeline(compilation.program, compilation.stream.onsets))
    warn_resolution(compilation)
    loops = any(r.name in LOOP_CHANNEL_OUTPUTS for r in chosen)
    options["program"] = compilation.program  # the notation is written from the score
    try:
        if isinstance(compilation, KitCompilation):
            written = write_kit_outputs(
                compilation,
                chosen,
                Path(args.output),
                score_name(args.file),
                options,
                lambda arm: loop_channels(args, arm, arm_name(compilation, arm)) if loops else {},
            )
        else:
            if loops:
                options.update(loop_channels(args, compilation))
            written = write_all(
                compilation.stream,
                chosen,
                Path(args.output),
                score_name(args.file),
                options,
                compilation.program.sources,
            )
    except OSError as error:
        raise ParameterError(f"cannot write to {args.output}: {error.strerror or error}") from None
    wait_freed()  # the folder holds the outputs and nothing else once they are reported
    print_summary(compilation, written)
    return 0


LOOP_CHANNEL_OUTPUTS = ("csv", "mat")  # the outputs that carry the closed-loop channels


def loop_channels(args, compilation: Compilation | ArmCompilation, arm: str | None = None) -> dict:
    """The closed-loop channels of the CSV and .mat: feedforward torque with a plant
    (``--plant``, or the controller's ``plant=``), the gain schedule with ``--gains``
    (a kit's ``arm``: its own table of a file of a table per arm)."""
    # Imported here: only builds that have a plant or gains pay for the preview package.
    stream = compilation.stream
    channels: dict[str, object] = {}
    path = args.plant or stream.controller.plant
    # Functions of a window of ticks: the renderers read them block by block.
    if path:
        from ..preview.feedforward import TorqueWindows
        from ..preview.plant import load_plant
        from ..preview.run import stick_of

        channels["torque"] = TorqueWindows(stream, load_plant(path), stick_of(compilation)[0])
    if args.gains:
        from ..preview.schedule import GainWindows, load_gain_file, load_gains

        table = load_gains(args.gains) if arm is None else load_gain_file(args.gains).for_arm(arm)
        channels["gains"] = GainWindows(stream, table)
    return channels


def arm_name(kit: KitCompilation, arm: ArmCompilation) -> str:
    """The name of one of ``kit``'s arms."""
    return next(name for name, c in kit.arms.items() if c is arm)


def print_summary(compilation: Compilation | KitCompilation, written: list[Path]) -> None:
    print(summary_line(compilation))
    for line in safety_lines(compilation):
        print(f"safety: {line}")
    for path in written:
        print(f"wrote {path}")
