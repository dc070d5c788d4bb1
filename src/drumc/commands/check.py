"""``drumc check FILE``: compile and verify a score, write nothing."""

from __future__ import annotations

import argparse
import sys

from ..compiler import Compilation, compile_loaded, compile_score
from ..ensemble import KitCompilation
from ..errors import ParameterError
from ..frontend import load_program
from ..render.resolution import resolution_warning
from ..slicing import Position, compile_slice, parse_position
from ..timeline import format_timeline


def add_source_argument(parser) -> None:
    parser.add_argument("file", metavar="FILE", help="score file (.drum)")


def _position(text: str) -> Position:
    try:
        return parse_position(text)
    except ParameterError as error:
        raise argparse.ArgumentTypeError(error.message) from None


def add_slice_arguments(parser) -> None:
    """``--from`` / ``--to``: compile only a passage (see drumc.slicing)."""
    parser.add_argument(
        "--from",
        dest="start",
        type=_position,
        metavar="POS",
        help="start at BAR:BEAT (5:1) or seconds (12.5s); the stick is prepared from home "
        "during a 0.25 s lead-in",
    )
    parser.add_argument(
        "--to",
        dest="stop",
        type=_position,
        metavar="POS",
        help="leave out every note from BAR:BEAT or seconds on (a note before it plays whole)",
    )


def compile_args(args) -> Compilation | KitCompilation:
    """The score of ``args.file``, or the passage ``--from``/``--to`` pick out of it."""
    if args.start is None and args.stop is None:
        return compile_score(args.file, cached=True)
    return compile_slice(args.file, args.start, args.stop)


def summary_line(compilation: Compilation | KitCompilation) -> str:
    """``NAME: duration, notes, impacts`` of a compile."""
    stream = compilation.stream
    n_notes, n_impacts = len(compilation.program.notes), len(stream.onsets)
    return (
        f"{stream.name}: {stream.duration:.3f} s, {n_notes} note{'s' if n_notes != 1 else ''}, "
        f"{n_impacts} impact{'s' if n_impacts != 1 else ''}"
    )


def warn_resolution(compilation: Compilation | KitCompilation) -> None:
    """One line on stderr when bounces are below the encoder's resolution (not an error)."""
    arms = compilation.arms if isinstance(compilation, KitCompilation) else {"": compilation}
    for name, arm in arms.items():
        warning = resolution_warning(arm.stream, arm.assembly.floor)
        if warning:
            print(f"arm {name}: {warning}" if name else warning, file=sys.stderr)


def safety_lines(compilation: Compilation | KitCompilation) -> list[str]:
    """The verdict's summary; for a kit, one per arm (``arm R: ok: ...``)."""
    if isinstance(compilation, KitCompilation):
        return [f"arm {name}: {v.summary()}" for name, v in compilation.verdicts.items()]
    return [compilation.verdict.summary()]


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "check",
        help="compile and verify a score without writing anything",
        description="Parse, resolve, place, realize, assemble and verify FILE against the "
        "controller's safety envelope. Prints a one-line summary and writes no file; "
        "exit code 0 when the score is playable, 2 with every error otherwise. Bounces "
        "below one encoder count are reported in one warning line on stderr (still 0).",
    )
    add_source_argument(parser)
    add_slice_arguments(parser)
    parser.add_argument(
        "--timeline",
        action="store_true",
        help="also print every note's position in beats and seconds",
    )
    parser.set_defaults(run=run)


def run(args) -> int:
    if args.start is None and args.stop is None:
        program = load_program(args.file)
        if not program.notes and not program.rests and program.motifs:
            # A motif library (an include): every motif resolved; a score plays them.
            n = len(program.motifs)
            print(f"OK {program.name}: a library of {n} motifs, nothing to play of its own")
            return 0
        compilation = compile_loaded(program, cached=True)
    else:
        compilation = compile_args(args)
    if args.timeline:
        print(format_timeline(compilation.program, compilation.stream.onsets))
    warn_resolution(compilation)
    print(f"OK {summary_line(compilation)}; safety {'; '.join(safety_lines(compilation))}")
    return 0
