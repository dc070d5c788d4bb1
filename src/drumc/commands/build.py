"""``drumc build FILE -o DIR``: compile a score and write every output.

Outputs are ``DIR/NAME<suffix>`` with NAME the score's file name without
``.drum``: the stream itself (``.angles.txt``), its onsets (``.onsets.csv``)
every registered renderer's file, and last the manifest (``.manifest.json``)
with the sha256 of all of them.  Nothing is written unless the whole
compile passes the safety check; then every output is rendered to a
temporary file in DIR and all are renamed into place only when all have
succeeded, so a failed build leaves earlier outputs byte-identical.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import difflib
import importlib
import importlib.util
import sys
from dataclasses import dataclass
from pathlib import Path

from .. import render
from ..compiler import Compilation, compile_file_full
from ..errors import ParameterError
from ..limits import MAX_AUDIO_RATE, MAX_SEED, MIN_AUDIO_RATE, flag
from ..outputs import staged_files, writable_folder
from ..render.manifest import write_manifest
from ..stream import MotorStream
from ..timeline import format_timeline
from .check import add_source_argument, summary_line, warn_resolution

ANGLE_BLOCK = 65536  # samples formatted per write: bounded memory, few calls


def write_angles(stream: MotorStream, path: str, options: dict) -> None:
    """The stream in rad, one sample per line, ``%.9f`` (byte-deterministic).

    Rounded toward the safe side at the limits (``MotorStream.written_angles``).
    """
    angles = stream.written_angles()
    with open(path, "w", encoding="ascii", newline="\n") as handle:
        for start in range(0, len(angles), ANGLE_BLOCK):
            block = angles[start : start + ANGLE_BLOCK].tolist()
            # One %-format per block is several times faster than np.savetxt.
            handle.write(("%.9f\n" * len(block)) % tuple(block))


def write_onsets(stream: MotorStream, path: str, options: dict) -> None:
    """One row per impact: time, speed, note index, stroke, and the score line/column."""
    with open(path, "w", encoding="utf-8", newline="") as handle:
        out = csv.writer(handle, lineterminator="\n")
        out.writerow(["time_s", "speed_rad_s", "note", "stroke", "line", "column"])
        for o in stream.onsets:
            line, column = (o.span.line, o.span.column) if o.span else ("", "")
            out.writerow([f"{o.time:.9f}", f"{o.speed:.6f}", o.note, o.stroke, line, column])


@dataclass(frozen=True)
class Output:
    name: str
    suffix: str
    help: str
    write: object  # write(stream, path, options); None for the manifest (see write_all)
    extra: str | None = None


CORE = (
    Output(
        "angles", ".angles.txt", "the motor-angle stream, rad, one sample per line", write_angles
    ),
    Output("onsets", ".onsets.csv", "impact times and speeds with their score lines", write_onsets),
)
MANIFEST = Output(
    "manifest",
    ".manifest.json",
    "rate, scaling, limits, sha256 of the other outputs and sources (JSON)",
    None,
)
# Optional extras with outputs, and the module each needs.
EXTRA_MODULES = {"plot": "matplotlib", "ros": "rosbags"}


def available_outputs() -> tuple[dict[str, Output], dict[str, str]]:
    """Every known output by name, and renderer modules that could not load (with why)."""
    outputs = {o.name: o for o in CORE}
    broken = {}
    for module in render.RENDERER_MODULES:
        try:
            importlib.import_module(f"{render.__name__}.{module}")
        except ImportError as error:
            broken[module] = str(error)
    for r in render.RENDERERS.values():
        outputs.setdefault(r.name, Output(r.name, r.suffix, r.help, r.write, r.extra))
    outputs[MANIFEST.name] = MANIFEST  # last: it hashes the others
    return outputs, broken


def register(subparsers) -> None:
    outputs, _ = available_outputs()
    width = max(len(o.name) for o in outputs.values())
    listing = "\n".join(f"  {o.name:<{width}}  NAME{o.suffix}: {o.help}" for o in outputs.values())
    parser = subparsers.add_parser(
        "build",
        help="compile a score and write the stream, onsets, controller files, MIDI, audio",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Compile FILE (parse, resolve, place, realize, assemble, verify) and\n"
        "write every output to DIR/NAME<suffix>, NAME being FILE's name without .drum.\n"
        "Nothing is written or replaced unless the whole build succeeds.",
        epilog=f"outputs:\n{listing}\n\n"
        "renderer options for --set: midi_note, midi_channel, midi_ppq, midi_soft,\n"
        "  midi_loud, midi_cc (a controller number for the angle track), midi_cc_rate,\n"
        "  midi_ramp_step; plus the audio flags above by their key (audio_rate, ...).\n\n"
        "exit status: 0 built, 2 source, parameter or safety errors (printed to stderr).",
    )
    add_source_argument(parser)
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
    parser.set_defaults(run=run)


def selected(args, outputs: dict[str, Output], broken: dict[str, str]) -> list[Output]:
    """The outputs the flags ask for, in registry order; unknown names are errors."""
    names = list(outputs)
    if args.only:
        names = [n.strip() for n in args.only.split(",") if n.strip()]
        for n in names:
            if n not in outputs:
                close = difflib.get_close_matches(n, outputs, n=1)
                why = f" ({broken[n]})" if n in broken else ""
                raise ParameterError(
                    f"--only: unknown output {n!r}{why}",
                    hint=f"did you mean {close[0]}?" if close else f"known: {', '.join(outputs)}",
                )
    chosen = [outputs[n] for n in names if n not in args.skip]
    if not args.only:
        missing = [o for o in chosen if o.extra is not None and not _extra_available(o.extra)]
        for o in missing:
            print(
                f"drumc: no {o.name} output (needs the '{o.extra}' extra: "
                f"pip install 'drumc[{o.extra}]')",
                file=sys.stderr,
            )
        chosen = [o for o in chosen if o not in missing]
    return chosen


def _extra_available(extra: str) -> bool:
    module = EXTRA_MODULES.get(extra)
    return module is None or importlib.util.find_spec(module) is not None


def renderer_options(args) -> dict:
    options = {
        "seed": args.seed,
        "audio_rate": args.audio_rate,
        "audio_format": args.audio_format,
        "snares": args.snares,
        "progress": sys.stderr.isatty(),
    }
    if args.sample:
        options["sample"] = args.sample
    known = {key for renderer in render.load_all().values() for key in renderer.options}
    for item in args.options:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParameterError(f"--set expects KEY=VALUE, got {item!r}")
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1)
            hint = f"did you mean {close[0]}?" if close else f"known: {', '.join(sorted(known))}"
            raise ParameterError(f"--set: no renderer reads {key!r}", hint=hint)
        options[key] = _parse_value(value.strip())
    return options


def _parse_value(text: str):
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    for kind in (int, float):
        with contextlib.suppress(ValueError):
            return kind(text)
    return text


def score_name(path: str) -> str:
    name = Path(path).name
    return name[: -len(".drum")] if name.endswith(".drum") else Path(name).stem


def write_all(
    stream: MotorStream,
    outputs: list[Output],
    folder: Path,
    name: str,
    options: dict,
    sources: tuple[str, ...] = (),
) -> list[Path]:
    """Render every output to a temporary file in ``folder``, then rename all into place.

    The manifest, when chosen, is written last, from the staged bytes of the
    others and the ``sources`` (``Program.sources``), and published with them.
    """
    targets = []
    staged: dict[str, Path] = {}
    with staged_files(folder) as stage:
        for out in outputs:
            if out.name == MANIFEST.name:
                continue
            if options.get("progress"):
                print(f"drumc: rendering {out.name} ...", file=sys.stderr)
            target = folder / f"{name}{out.suffix}"
            staged[target.name] = stage(target)
            out.write(stream, str(staged[target.name]), options)
            targets.append(target)
        if any(out.name == MANIFEST.name for out in outputs):
            target = folder / f"{name}{MANIFEST.suffix}"
            write_manifest(stage(target), stream, staged, sources)
            targets.append(target)
    return targets


def run(args) -> int:
    writable_folder(args.output)
    outputs, broken = available_outputs()
    chosen = selected(args, outputs, broken)
    options = renderer_options(args)
    compilation = compile_file_full(args.file)
    if args.timeline:
        print(format_timeline(compilation.program, compilation.stream.onsets))
    warn_resolution(compilation)
    options.update(loop_channels(args, compilation))
    try:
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
    print_summary(compilation, written)
    return 0


def loop_channels(args, compilation: Compilation) -> dict:
    """The closed-loop channels of the CSV and .mat: feedforward torque with a plant
    (``--plant``, or the controller's ``plant=``), the gain schedule with ``--gains``."""
    # Imported here: only builds that have a plant or gains pay for the preview package.
    stream, channels = compilation.stream, {}
    path = args.plant or stream.controller.plant
    if path:
        from ..preview.feedforward import feedforward_torque
        from ..preview.plant import load_plant
        from ..preview.run import stick_of

        channels["torque"] = feedforward_torque(stream, load_plant(path), stick_of(compilation)[0])
    if args.gains:
        from ..preview.schedule import gain_schedule, load_gains

        channels["gains"] = gain_schedule(stream, load_gains(args.gains))
    return channels


def print_summary(compilation: Compilation, written: list[Path]) -> None:
    print(summary_line(compilation))
    print(f"safety: {compilation.verdict.summary()}")
    for path in written:
        print(f"wrote {path}")
