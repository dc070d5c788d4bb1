"""Read a Standard MIDI File (type 0 or 1, with mido): percussion hits, tempo map, meters.

Every event keeps its absolute tick; times in seconds come from the file's
own tempo map (set_tempo events of any track, 120 bpm before the first, as
the MIDI standard says), summed exactly in rationals so a hit's time is the
one a sequencer plays.  Errors name the file and the MIDI track and tick.
"""

from __future__ import annotations

import math
import os
import struct
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import mido

from ..errors import DrumcError
from ..limits import MAX_BPM, MAX_NUMERATOR, MAX_SOURCE_BYTES, MIN_BPM

DEFAULT_TEMPO_US = 500_000  # 120 bpm: the MIDI standard's tempo before any set_tempo


@dataclass(frozen=True, slots=True)
class Hit:
    """A note_on with velocity > 0 on the percussion channel."""

    track: int
    tick: int
    note: int
    velocity: int


@dataclass(frozen=True, slots=True)
class Meter:
    tick: int
    numerator: int
    denominator: int


@dataclass(frozen=True, slots=True)
class Tempo:
    tick: int
    us: int  # microseconds per quarter note

    @property
    def bpm(self) -> float:
        return 60e6 / self.us


@dataclass(frozen=True, eq=False)
class DrumTrack:
    """What the importer takes from a MIDI file."""

    file: str
    ppq: int
    hits: tuple[Hit, ...]  # sorted by tick, then track
    tempos: tuple[Tempo, ...]  # sorted, the first at tick 0
    meters: tuple[Meter, ...]  # sorted, as written (not yet on bar lines)
    channels: frozenset[int]  # 0-based channels that carry notes at all

    def seconds(self, tick: int) -> Fraction:
        """The exact clock time of ``tick`` (s) under the file's tempo map."""
        total, prev = Fraction(0), self.tempos[0]
        for tempo in self.tempos[1:]:
            if tempo.tick >= tick:
                break
            total += Fraction((tempo.tick - prev.tick) * prev.us, self.ppq * 1_000_000)
            prev = tempo
        return total + Fraction((tick - prev.tick) * prev.us, self.ppq * 1_000_000)


def where(file: str, track: int, tick: int) -> str:
    return f"{file}: track {track}, tick {tick}"


def read(path: str | os.PathLike, channel: int) -> DrumTrack:
    """The hits on 0-based ``channel``, the tempos and meters of the MIDI file ``path``."""
    file = str(path)
    midi = _load(Path(path))
    if midi.type == 2:
        raise DrumcError(f"{file}: a type 2 MIDI file (independent patterns) cannot be imported")
    hits, tempos, meters, channels = [], [], [], set()
    for index, track in enumerate(midi.tracks):
        tick = 0
        for msg in track:
            tick += msg.time
            if msg.type == "note_on" and msg.velocity > 0:
                channels.add(msg.channel)
                if msg.channel == channel:
                    hits.append(Hit(index, tick, msg.note, msg.velocity))
            elif msg.type == "set_tempo":
                tempos.append(_tempo(file, index, tick, msg.tempo))
            elif msg.type == "time_signature":
                meters.append(_meter(file, index, tick, msg.numerator, msg.denominator))
    tempos.sort(key=lambda t: t.tick)
    if not tempos or tempos[0].tick > 0:
        tempos.insert(0, Tempo(0, DEFAULT_TEMPO_US))
    return DrumTrack(
        file=file,
        ppq=midi.ticks_per_beat,
        hits=tuple(sorted(hits, key=lambda h: (h.tick, h.track, h.note))),
        tempos=tuple(_last_per_tick(tempos)),
        meters=tuple(sorted(meters, key=lambda m: m.tick)),
        channels=frozenset(channels),
    )


def _load(path: Path) -> mido.MidiFile:
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise DrumcError(f"MIDI file not found: {str(path)!r}") from None
    except OSError as error:
        raise DrumcError(f"cannot read MIDI file {str(path)!r}: {error.strerror}") from None
    if size > MAX_SOURCE_BYTES:
        raise DrumcError(f"{path}: {size} bytes is too big for a MIDI file")
    try:
        with path.open("rb") as handle:
            if handle.read(4) != b"MThd":
                raise DrumcError(f"{path}: not a MIDI file (it does not begin with 'MThd')")
        midi = mido.MidiFile(path, clip=True)
    except (OSError, EOFError, ValueError, KeyError, IndexError, struct.error) as error:
        raise DrumcError(f"{path}: not a readable MIDI file: {error}") from None
    if midi.ticks_per_beat <= 0 or midi.ticks_per_beat > 0x7FFF:
        raise DrumcError(
            f"{path}: time division {midi.ticks_per_beat} is not ticks per quarter note "
            "(SMPTE time code files cannot be imported)"
        )
    return midi


def _tempo(file: str, track: int, tick: int, us: int) -> Tempo:
    bpm = 60e6 / us if us > 0 else math.inf
    if not MIN_BPM <= bpm <= MAX_BPM:
        raise DrumcError(
            f"{where(file, track, tick)}: tempo {bpm:g} bpm is outside "
            f"[{MIN_BPM:g}, {MAX_BPM:g}] bpm"
        )
    return Tempo(tick, us)


def _meter(file: str, track: int, tick: int, numerator: int, denominator: int) -> Meter:
    if not 1 <= numerator <= MAX_NUMERATOR or denominator not in (1, 2, 4, 8, 16, 32, 64):
        raise DrumcError(
            f"{where(file, track, tick)}: time signature {numerator}/{denominator} cannot be "
            f"a score's meter (1..{MAX_NUMERATOR} beats of 1, 2, 4, …, 64)"
        )
    return Meter(tick, numerator, denominator)


def _last_per_tick(tempos: list[Tempo]) -> list[Tempo]:
    """One tempo per tick (the last written wins) and no repeats of the tempo in force."""
    out: list[Tempo] = []
    for tempo in tempos:
        if out and out[-1].tick == tempo.tick:
            out.pop()
        if not out or out[-1].us != tempo.us:
            out.append(tempo)
    return out
