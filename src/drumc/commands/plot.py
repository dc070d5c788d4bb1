"""``drumc plot TARGET``: the angle with its impacts and the grip below (thesis Figs. 24-28).

TARGET is a library stroke name or a score file; for a score, ``--notes`` or
``--start``/``--end`` pick a window.  The file type follows ``-o``'s suffix
(.png or .svg).  A kit score (several arms) gives one image per arm,
``FILE.ARM.png`` as ``drumc build`` names its plots, all over the same window;
``--arm NAME`` plots that arm alone to FILE.  Needs the ``plot`` extra
(matplotlib).
"""

from __future__ import annotations

import os
from pathlib import Path

from .. import frontend, library
from ..compiler import Compilation, compile_loaded
from ..ensemble import ArmCompilation, KitCompilation
from ..errors import ParameterError
from ..limits import MAX_DURATION_S, flag
from ..outputs import writable_folder
from ..render import plot
from ..render.arms import arm_file_name


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "plot",
        help="plot a library stroke or a score: angle, impacts and grip (PNG/SVG)",
        description="Plot TARGET, a library stroke name or a score file (.drum): the stick "
        "angle with the impacts marked and, below, the thumb's grip acceleration, like the "
        "thesis's Figs. 24-28. For a score, --notes or --start/--end select a window. "
        "Needs matplotlib (pip install 'drumc[plot]').",
    )
    parser.add_argument(
        "target",
        metavar="TARGET",
        help=f"a score file, or a library stroke: {', '.join(frontend.rdp_strokes())}",
    )
    parser.add_argument(
        "-o",
        "--output",
        metavar="FILE",
        help="image to write, .png or .svg (default: TARGET's name + .png in this folder)",
    )
    parser.add_argument(
        "--notes",
        metavar="A-B",
        help="score notes A to B inclusive, numbered as in 'drumc check --timeline' (or one: A)",
    )
    window = flag(float, 0.0, MAX_DURATION_S, "s")
    parser.add_argument("--start", type=window, metavar="S", help="window start, s")
    parser.add_argument("--end", type=window, metavar="S", help="window end, s")
    parser.add_argument("--title", help="figure title (default: the stroke or score name)")
    parser.add_argument(
        "--arm",
        metavar="NAME",
        help="on a kit score, plot this arm alone (default: every arm, FILE.ARM.png each)",
    )
    parser.set_defaults(run=run)


def _is_score(target: str) -> bool:
    return target.endswith(".drum") or os.path.isfile(target) or os.sep in target


def parse_notes(text: str) -> tuple[int, int]:
    """``A-B`` or ``A`` → (A, B), note indices with A <= B."""
    first, _, last = text.partition("-")
    try:
        a, b = int(first), int(last or first)
    except ValueError:
        raise ParameterError(f"--notes expects A-B or A (note numbers), got {text!r}") from None
    if not 0 <= a <= b:
        raise ParameterError(f"--notes needs 0 <= A <= B, got {text!r}")
    return a, b


def note_window(compilation, first: int, last: int) -> tuple[float, float]:
    """Seconds from the start of note ``first`` to the end of note ``last``."""
    rate = compilation.stream.rate
    spans = [
        s for s in compilation.assembly.segments if s.kind == "note" and first <= s.note <= last
    ]
    if not spans:
        count = len(compilation.program.notes)
        raise ParameterError(f"--notes {first}-{last}: the score has notes 0..{count - 1}")
    return spans[0].start / rate, spans[-1].stop / rate


def kit_note_window(compilation: KitCompilation, first: int, last: int) -> tuple[float, float]:
    """``note_window`` over every arm: an arm's segments keep the kit's note numbers,
    the numbers of its timeline."""
    notes = compilation.program.notes
    if not 0 <= first <= last < len(notes):
        raise ParameterError(f"--notes {first}-{last}: the score has notes 0..{len(notes) - 1}")
    spans = [
        (s.start / arm.stream.rate, s.stop / arm.stream.rate)
        for arm in compilation.arms.values()
        for s in arm.assembly.segments
        if s.kind == "note" and s.note is not None and first <= s.note <= last
    ]
    return min(a for a, _ in spans), max(b for _, b in spans)


def _window(args, compilation) -> tuple[float | None, float | None]:
    start, end = args.start, args.end
    if args.notes:
        first, last = parse_notes(args.notes)
        if isinstance(compilation, KitCompilation):
            lo, hi = kit_note_window(compilation, first, last)
        else:
            lo, hi = note_window(compilation, first, last)
        start = lo if start is None else start
        end = hi if end is None else end
    return start, end


def _plot_score(args, output: Path) -> list[Path]:
    compilation = compile_loaded(frontend.load_program(args.target))
    start, end = _window(args, compilation)
    arms: dict[str | None, Compilation | ArmCompilation]
    if not isinstance(compilation, KitCompilation):
        if args.arm is not None:
            raise ParameterError(f"--arm {args.arm}: {args.target} plays one stick, not a kit")
        arms = {None: compilation}
    elif args.arm is None:
        arms = {name: arm for name, arm in compilation.arms.items()}
    elif args.arm in compilation.arms:
        arms = {None: compilation.arms[args.arm]}
    else:
        known = ", ".join(compilation.arms)
        raise ParameterError(f"--arm {args.arm}: the kit's arms are {known}")
    written = []
    for arm, c in arms.items():
        several = arm is not None and len(arms) > 1
        name = arm_file_name(output.stem, arm or "", output.suffix, several)
        title = args.title or (f"{Path(args.target).stem}, arm {arm}" if several else None)
        path = plot.plot_stream(
            c.stream,
            output.with_name(name),
            grip=c.stream.grip,
            start=start,
            end=end,
            floor=c.assembly.floor,
            title=title,
        )
        written.append(path)
    return written


def run(args) -> int:
    score = _is_score(args.target)
    name = Path(args.target).name.removesuffix(".drum") if score else args.target
    output = Path(args.output) if args.output else Path(f"{name}.png")
    plot.check_suffix(output)  # before a compile, not after it
    writable_folder(output.parent, "plot folder")
    if score:
        written = _plot_score(args, output)
    else:
        if args.notes or args.start is not None or args.end is not None or args.arm:
            raise ParameterError(
                "--notes, --start, --end and --arm apply to scores, not to a stroke"
            )
        result = library.simulate(frontend.stroke(args.target))
        written = [plot.plot_stroke(result, output, title=args.title or args.target)]
    for path in written:
        print(f"wrote {path}")
    return 0
