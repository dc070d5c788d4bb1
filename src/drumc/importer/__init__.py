"""``drumc import``: a MIDI drum track → a kit score that plays every hit at its own time.

read (mido) → map notes to drums → stick (an arm and a stretch per hit) →
write the score text → compile it (every arm verified) → publish it.  The
score has the file's tempo map and meters, one impact-anchored ``hit``
stroke per MIDI note at its exact tick (``BAR:BEAT±P/Q``) with the note's
velocity as ``vel=``; see docs/import.md.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import DrumcError, raise_collected
from ..lang.resolve import Orchestra, find_orchestra, load_orchestra
from ..physics.spec import BounceStroke
from . import drummap, midifile
from .grid import BarGrid, describe
from .schedule import Placed, Scheduler, Stuck

IMPORT_STROKE = "hit"  # orchestra/kit.orc's hard, quick stroke
ORIGIN_S = 1.0  # free time before bar 1: the first hit's drop and preparation from home


@dataclass(frozen=True, eq=False)
class Imported:
    text: str
    hits: tuple[midifile.Hit, ...]
    stuck: tuple[Stuck, ...]
    warnings: tuple[str, ...]
    orchestra: Orchestra
    first_note: int  # the line of the score's first note; hit k is on line first_note + k
    wheres: tuple[str, ...]  # each hit's file, track, tick and position, for messages


def import_midi(
    midi: str | os.PathLike,
    output: str | os.PathLike,
    map_file: str | os.PathLike | None = None,
    orchestra: str = "kit",
) -> Imported:
    """The score text for ``midi`` (to be written at ``output``), checked but not written."""
    out = Path(output)
    orc, orc_ref = _orchestra(orchestra, out.parent)
    kit = orc.kit
    assert kit is not None
    dmap = drummap.load(map_file, kit)
    track = midifile.read(midi, dmap.channel - 1)
    if not track.hits:
        raise DrumcError(_no_percussion(track, dmap.channel))
    _check_notes(track, dmap)
    grid = BarGrid(track)
    hits, warnings = _unique(track)
    placed = [
        Placed(
            float(track.seconds(h.tick)) + ORIGIN_S,
            dmap.notes[h.note],
            h.velocity,
            describe(track, grid, h.track, h.tick),
        )
        for h in hits
    ]
    stuck = Scheduler(kit, _stroke(orc, orchestra)).stick(placed)
    text, first_note = _score(track, grid, orc_ref, hits, placed, stuck)
    wheres = tuple(p.where for p in placed)
    warned = (*grid.warnings, *warnings)
    return Imported(text, tuple(hits), tuple(stuck), warned, orc, first_note, wheres)


def _orchestra(name: str, folder: Path) -> tuple[Orchestra, str]:
    """The kit orchestra ``name`` and how the score (in ``folder``) names it."""
    try:
        path = find_orchestra(name, folder)
        ref = name
    except FileNotFoundError:
        try:
            path = find_orchestra(name, Path.cwd())
        except FileNotFoundError:
            raise DrumcError(f"cannot find orchestra {name!r}") from None
        ref = os.path.relpath(path, folder.resolve())
    orc = load_orchestra(path)
    if orc.kit is None:
        raise DrumcError(
            f'orchestra {name!r} declares no arm: drumc import plays a kit (orchestra "kit")'
        )
    return orc, ref


def _stroke(orc: Orchestra, name: str) -> BounceStroke:
    spec = orc.strokes.get(IMPORT_STROKE)
    if not isinstance(spec, BounceStroke):
        raise DrumcError(
            f"orchestra {name!r} has no bounce stroke {IMPORT_STROKE!r} for imported hits",
            hint='include "kit" in it, which defines one',
        )
    return spec


def _no_percussion(track: midifile.DrumTrack, channel: int) -> str:
    others = ", ".join(str(c + 1) for c in sorted(track.channels))
    found = f"its notes are on channel {others}" if others else "it has no notes at all"
    return (
        f"{track.file}: no percussion: no note on MIDI channel {channel} (the drum channel); "
        f"{found}"
    )


def _check_notes(track: midifile.DrumTrack, dmap: drummap.DrumMap) -> None:
    """Every percussion note must have a drum in the map: one error per missing note."""
    first: dict[int, tuple[midifile.Hit, int]] = {}
    for hit in track.hits:
        if hit.note not in dmap.notes:
            seen, count = first.get(hit.note, (hit, 0))
            first[hit.note] = (seen, count + 1)
    errors = [
        DrumcError(
            f"{midifile.where(track.file, h.track, h.tick)}: percussion note {note} has no drum "
            f"in the drum map {dmap.file} ({count} hit{'s' if count > 1 else ''})",
            hint="map it to a drum with --map FILE (see docs/import.md)",
        )
        for note, (h, count) in sorted(first.items())
    ]
    raise_collected(errors)


def _unique(track: midifile.DrumTrack) -> tuple[list[midifile.Hit], list[str]]:
    """The hits with repeats of a note at one tick merged (the loudest kept)."""
    by_key: dict[tuple[int, int], midifile.Hit] = {}
    for hit in track.hits:
        key = (hit.tick, hit.note)
        if key not in by_key or hit.velocity > by_key[key].velocity:
            by_key[key] = hit
    merged = len(track.hits) - len(by_key)
    warnings = [f"{track.file}: {merged} repeated note(s) at one tick merged"] if merged else []
    return sorted(by_key.values(), key=lambda h: (h.tick, h.note)), warnings


def _score(track, grid: BarGrid, orc_ref: str, hits, placed, stuck) -> tuple[str, int]:
    lines = [
        f"; imported by drumc import from {Path(track.file).name}: "
        f"{len(hits)} hits, {track.ppq} ticks per quarter note",
        "; every hit at its own tick (BAR:BEAT+P/Q), struck on the beat: anchor impact",
        f'orchestra "{orc_ref}"',
        f"origin {ORIGIN_S:g}s",
        "anchor impact",
        "sticking written",
        *grid.meter_lines(),
    ]
    for tempo in track.tempos:
        lines.append(f"tempo {grid.position(tempo.tick)} {tempo.bpm:.12g}")
    first_note = len(lines) + 1
    for hit, where, stick in zip(hits, placed, stuck, strict=True):
        stretch = "" if stick.stretch == 1.0 else f" stretch={stick.stretch:g}"
        lines.append(
            f"i {grid.position(hit.tick)} {IMPORT_STROKE} {stick.arm} on={where.drum} "
            f"vel={hit.velocity}{stretch}"
        )
    return "\n".join(lines) + "\n", first_note
