"""The drum map: General MIDI percussion notes → the kit's drums, and the channel.

The shipped map (``drumc/data/gm_drums.toml``) maps the GM percussion notes
to the drums of ``orchestra/kit.orc``; ``--map FILE`` replaces it as a whole.
A map is a TOML table: ``channel = 10`` (1-based, optional) and a ``[notes]``
table of ``NOTE = "DRUM"``.  Every note must be a MIDI note number 0..127 and
every drum a drum of the orchestra that an arm reaches; errors point at the
line of the map.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import DrumcError, Span, did_you_mean, raise_collected
from ..kit import Kit
from ..sources import parse_table, read_text

DEFAULT_MAP = Path(__file__).resolve().parent.parent / "data" / "gm_drums.toml"
GM_CHANNEL = 10


@dataclass(frozen=True, slots=True)
class DrumMap:
    file: str
    channel: int  # 1-based
    notes: dict[int, str]


def load(path: str | os.PathLike | None, kit: Kit) -> DrumMap:
    """The map at ``path`` (None: the shipped GM map), checked against ``kit``."""
    file = str(path or DEFAULT_MAP)
    text = read_text(Path(file), "drum map")
    table = parse_table(text, file, "drum map")
    errors: list[DrumcError] = []
    unknown = sorted(set(table) - {"channel", "notes"})
    for key in unknown:
        errors.append(DrumcError(f"unknown drum map key {key!r}", _span(text, file, key)))
    channel = table.get("channel", GM_CHANNEL)
    if isinstance(channel, bool) or not isinstance(channel, int) or not 1 <= channel <= 16:
        errors.append(
            DrumcError(
                f"the drum map's channel must be 1..16, got {channel!r}",
                _span(text, file, "channel"),
            )
        )
    notes = table.get("notes", {})
    if not isinstance(notes, dict) or not notes:
        raise_collected(errors)
        raise DrumcError(f'{file}: the drum map needs a [notes] table of NOTE = "DRUM"')
    mapped: dict[int, str] = {}
    for key, drum in notes.items():
        error = _entry(key, drum, kit)
        if error:
            errors.append(DrumcError(error[0], _span(text, file, key), hint=error[1]))
        else:
            mapped[int(key)] = drum
    raise_collected(errors)
    return DrumMap(file, channel if isinstance(channel, int) else GM_CHANNEL, mapped)


def _entry(key: str, drum, kit: Kit) -> tuple[str, str | None] | None:
    """(message, hint) of a bad ``key = drum`` line, None if it is good."""
    if not re.fullmatch(r"\d{1,3}", key) or int(key) > 127:
        return f"unknown note {key!r}: a MIDI note number is 0..127", None
    if not isinstance(drum, str):
        return f"note {key} must name a drum (a string), got {drum!r}", None
    if drum not in kit.drums:
        return f"note {key}: unknown drum {drum!r}", did_you_mean(drum, kit.drums, list_all=True)
    if not kit.reaching(drum):
        return f"note {key}: no arm of the kit reaches drum {drum!r}", None
    return None


def _span(text: str, file: str, key: str) -> Span | None:
    """The line where ``key`` is set (TOML readers give values, not places)."""
    pattern = re.compile(rf'^\s*"?{re.escape(key)}"?\s*=', re.MULTILINE)
    match = pattern.search(text)
    if match is None:
        return None
    line = text.count("\n", 0, match.start()) + 1
    column = match.start() - (text.rfind("\n", 0, match.start()) + 1) + 1
    column += len(match[0]) - len(match[0].lstrip())
    return Span(file, line, column, text=text)
