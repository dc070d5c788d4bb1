"""``drumc import FILE.mid -o FILE.drum``: a MIDI drum track as a kit score."""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

from ..compiler import compile_loaded
from ..errors import DrumcError, ErrorList, in_source_order
from ..frontend import program_from_text
from ..importer import Imported, import_midi
from ..outputs import atomic_write, writable_folder


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "import",
        help="turn a MIDI drum track into a kit score, every hit at its own time",
        description="Read a type 0 or 1 MIDI file and write a score for a kit orchestra: "
        "the percussion notes (channel 10, or the map's) on the kit's drums by a General "
        "MIDI map, each at its exact tick, anchored at its impact, its velocity as vel=; "
        "the file's tempo map and meters as tempo and meter lines; an arm and a time "
        "stretch chosen for every hit so that it is playable. The score is compiled and "
        "verified arm by arm before it is written; nothing is written otherwise.",
        epilog="exit status: 0 written, 2 bad input or a hit no arm can play (printed to stderr).",
    )
    parser.add_argument("file", metavar="FILE.mid", help="MIDI file (type 0 or 1)")
    parser.add_argument("-o", "--output", metavar="FILE.drum", required=True, help="score to write")
    parser.add_argument(
        "--map",
        metavar="MAP",
        help='drum map (TOML: channel = 10, [notes] NOTE = "DRUM"), replacing the shipped '
        "General MIDI map",
    )
    parser.add_argument(
        "--orchestra",
        metavar="NAME",
        default="kit",
        help="kit orchestra to play it on (default: kit)",
    )
    parser.set_defaults(run=run)


def run(args) -> int:
    out = Path(args.output)
    writable_folder(out.parent, "folder of the score")
    imported = import_midi(args.file, out, args.map, args.orchestra)
    verify(imported, out)
    for warning in imported.warnings:
        print(f"drumc: warning: {warning}", file=sys.stderr)
    with atomic_write(out, "w", encoding="utf-8") as handle:
        handle.write(imported.text)
    arms = Counter(s.arm for s in imported.stuck)
    squeezed = sum(1 for s in imported.stuck if s.stretch < 1)
    per_arm = ", ".join(f"{arm} {n}" for arm, n in sorted(arms.items()))
    print(f"wrote {out}: {len(imported.hits)} hits (arms: {per_arm}; {squeezed} squeezed)")
    return 0


def verify(imported: Imported, out: Path) -> None:
    """Compile the score as written; its errors are reported at the MIDI hits they concern."""
    try:
        program = program_from_text(imported.text, str(out), imported.orchestra)
        compile_loaded(program, cached=True)  # stored: the build of this score reuses it
    except DrumcError as error:
        errors = getattr(error, "errors", [error])
        raise ErrorList([_at_hit(e, imported) for e in in_source_order(errors)]) from None


def _at_hit(error: DrumcError, imported: Imported) -> DrumcError:
    span = error.span
    index = span.line - imported.first_note if span is not None else -1
    if not 0 <= index < len(imported.wheres):
        return error
    return DrumcError(f"{imported.wheres[index]}: {error.message}", hint=error.hint)
