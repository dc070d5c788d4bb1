"""MIDI preview: one drum note per impact, on the score's own tempo and meters.

A type-1 file: track 0 carries tempo, time signatures and the note markers;
track 1 the drum notes; track 2, if asked for, the stick angle as a control
change.  The score's tempo map (ramps stepped every ``ramp_step`` beats) is
written first; every event time in seconds is then turned into ticks by
inverting *this file's* stepped tempo map, so a reader that sums
``tick2second`` over the tempo changes gets the compiled times back to within
one tick.  Events are kept in absolute ticks and turned into deltas only when
a track is built.

Free time before beat 0 (a score ``origin`` later than 0 s) becomes a pickup
bar of n/4 at about the score's first tempo, the tempo tuned so it lasts
exactly that long: bar 1 of the score is then bar 2 of the file, on a bar
line, and ticks in the free time are as fine as in the score (a single 4/4
bar would stretch a 30 s prelude to 7.8 ms per tick).  Preludes longer than
PICKUP_MAX_BEATS quarters become several equal pickup bars.  Without a tempo
map: 120 bpm in 4/4.
"""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import IO, Any

import mido
import numpy as np
from mido.midifiles.meta import meta_charset
from mido.midifiles.midifiles import write_chunk, write_track

from ..dynamics import VelocityCurve
from ..errors import ParameterError
from ..outputs import atomic_write
from ..stream import MotorStream
from . import register

GM_SNARE = 38  # General MIDI acoustic snare
DRUM_CHANNEL = 10  # General MIDI percussion channel (1-based; mido's channel 9)
PPQ = 960
NOTE_SECONDS = 0.05  # note length; cut short where the next impact comes sooner
DEFAULT_BPM = 120.0  # used only when the stream has no tempo map
DEFAULT_METER = (4, 4)
MAX_TEMPO_US = 0xFFFFFF  # largest µs per quarter a set_tempo event can hold
PICKUP_MAX_BEATS = 64  # longest pickup bar (quarters) before it is split into several


def _number(name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{name} must be a number, got {value!r}")


def _in_range(name: str, value, lo: int, hi: int) -> None:
    if not (isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi):
        raise ParameterError(f"{name} must be an integer in {lo}..{hi}, got {value!r}")


@dataclass(frozen=True)
class MidiOptions:
    """note: GM note number; channel: 1..16 (10 = GM drums); angle_cc: controller
    number for the angle track (None: no track), sampled at ``cc_rate`` Hz."""

    note: int = GM_SNARE
    channel: int = DRUM_CHANNEL
    ppq: int = PPQ
    velocity: VelocityCurve = VelocityCurve()
    angle_cc: int | None = None
    cc_rate: float = 100.0
    ramp_step: float = 0.125
    # A kit: (drum, GM note) of every drum; each impact sounds its drum's note.
    drum_notes: tuple[tuple[str, int], ...] = ()

    def __post_init__(self) -> None:
        _in_range("MIDI note", self.note, 0, 127)
        _in_range("MIDI channel", self.channel, 1, 16)
        _in_range("MIDI ticks per quarter", self.ppq, 24, 32767)
        if self.angle_cc is not None:
            _in_range("MIDI angle controller", self.angle_cc, 0, 119)
        _number("MIDI cc rate", self.cc_rate)
        _number("MIDI ramp step", self.ramp_step)
        if not (math.isfinite(self.cc_rate) and 0 < self.cc_rate <= 1000):
            raise ParameterError(f"MIDI cc rate must be in (0, 1000] Hz, got {self.cc_rate!r}")
        if not (math.isfinite(self.ramp_step) and self.ramp_step > 0):
            raise ParameterError(f"MIDI ramp step must be > 0 beats, got {self.ramp_step!r}")

    @classmethod
    def from_options(cls, options: dict) -> MidiOptions:
        """From renderer options: midi_note, midi_channel, midi_ppq, midi_soft,
        midi_loud, midi_cc, midi_cc_rate, midi_ramp_step."""
        curve = VelocityCurve(options.get("midi_soft", 0.3), options.get("midi_loud", 30.0))
        return cls(
            note=options.get("midi_note", GM_SNARE),
            channel=options.get("midi_channel", DRUM_CHANNEL),
            ppq=options.get("midi_ppq", PPQ),
            velocity=curve,
            angle_cc=options.get("midi_cc"),
            cc_rate=options.get("midi_cc_rate", 100.0),
            ramp_step=options.get("midi_ramp_step", 0.125),
            drum_notes=kit_notes(options.get("kit")),
        )


def kit_notes(kit) -> tuple[tuple[str, int], ...]:
    """(drum, GM note) of every drum of a kit (``drumc.kit.Kit``); () without one."""
    return tuple((d, kit.sound(d).note) for d in kit.drums) if kit is not None else ()


class TickMap:
    """The file's stepped tempo map: segment i starts at tick ``ticks[i]``, tempo ``tempos[i]``."""

    def __init__(self, ticks: np.ndarray, tempos: np.ndarray, ppq: int):
        self.ticks, self.tempos, self.ppq = ticks, tempos, ppq
        lengths = np.diff(ticks) * tempos[:-1] / (ppq * 1e6)
        self.starts = np.concatenate([[0.0], np.cumsum(lengths)])  # seconds at segment starts

    def to_ticks(self, seconds) -> np.ndarray:
        """Nearest tick of each time (s), (k,) → (k,) int64."""
        t = np.asarray(seconds, dtype=float)
        i = np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, None)
        exact = self.ticks[i] + (t - self.starts[i]) * self.ppq * 1e6 / self.tempos[i]
        return np.rint(exact).astype(np.int64)


def _pickup(lead_seconds: float, first_us: int) -> tuple[int, int]:
    """(bars, quarters per bar) of the pickup: about ``first_us`` per quarter, whole bars.

    At least enough quarters that their tempo fits a set_tempo event.
    """
    slowest = math.ceil(lead_seconds * 1e6 / MAX_TEMPO_US)
    beats = max(1, slowest, round(lead_seconds * 1e6 / first_us))
    bars = math.ceil(beats / PICKUP_MAX_BEATS)
    return bars, math.ceil(beats / bars)


def _tempo_us(bpm: float) -> int:
    us = round(60e6 / bpm)
    if us > MAX_TEMPO_US:
        raise ParameterError(
            f"a MIDI file cannot hold a tempo of {bpm:g} bpm: the slowest is "
            f"{60e6 / MAX_TEMPO_US:.2f} bpm (16.7 s per quarter note)"
        )
    return us


def _file_steps(tempo_map, options: MidiOptions):
    """(shift, [(file beat, µs)], pickup bar in quarters or 0).

    File beat = score beat + shift; the tempo steps start at file beat 0.
    """
    steps = [(b, _tempo_us(bpm)) for b, bpm in tempo_map.tempo_events(options.ramp_step)]
    lead = float(tempo_map.seconds(0.0))  # clock time of beat 0
    if lead > 0:
        bars, per_bar = _pickup(lead, _from_zero(steps)[0][1])
        shift = float(bars * per_bar)
        pickup = [(0.0, round(lead * 1e6 / shift))]
        return shift, pickup + [(b + shift, us) for b, us in steps], per_bar
    shift = -float(tempo_map.beats(0.0))
    steps = [(b + shift, us) for b, us in steps]
    return shift, _from_zero(steps), 0


def _from_zero(events: list[tuple]) -> list[tuple]:
    """Events at positions > 0, led by the last one at or before 0 moved to 0."""
    before = [(0, *rest) for at, *rest in events if at <= 0][-1:]
    return before + [e for e in events if e[0] > 0]


def tempo_grid(tempo_map, options: MidiOptions):
    """(TickMap, [(tick, µs)], [(tick, num, den)]) of the file for a score tempo map."""
    ppq = options.ppq
    if tempo_map is None:
        tempo = round(60e6 / DEFAULT_BPM)
        return TickMap(np.array([0]), np.array([tempo]), ppq), [(0, tempo)], [(0, *DEFAULT_METER)]
    meters = tempo_map.meter_events()
    shift, steps, pickup = _file_steps(tempo_map, options)
    tempo_events = _dedupe([(round(b * ppq), us) for b, us in steps])
    meter_events = [(round((b + shift) * ppq), n, d) for b, n, d in meters]
    if pickup:
        meter_events.insert(0, (0, pickup, 4))
    ticks = np.array([t for t, _ in tempo_events], dtype=np.int64)
    tempos = np.array([us for _, us in tempo_events], dtype=float)
    return TickMap(ticks, tempos, ppq), tempo_events, _from_zero(meter_events)


def _dedupe(events: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """One tempo per tick (the last wins) and no repeats of the current tempo."""
    out: list[tuple[int, int]] = []
    for tick, us in events:
        if out and out[-1][0] == tick:
            out.pop()
        if not out or out[-1][1] != us:
            out.append((tick, us))
    return out


def _track(messages: Iterable[mido.Message | mido.MetaMessage], name: str) -> Iterator:
    """A track's messages, lazily: its name, then ``messages`` (mido ends it when writing)."""
    yield mido.MetaMessage("track_name", name=name, time=0)
    yield from messages


EVENT_CHUNK = 1 << 14  # events converted to Python ints at a time


def _in_order(ticks: np.ndarray, order: np.ndarray, make: Callable[[int, int], Any]) -> Iterator:
    """Events i in (tick, order) order, tied events in index order, each ``make(i, delta)``.

    Only the tick and order columns are held; each message is built as it is written,
    and the columns become Python ints ``EVENT_CHUNK`` at a time (a four-hour piece has
    some 300 000 note events: as lists of ints, ~20 MB).
    """
    sequence = np.lexsort((order, ticks))  # stable: ties keep their index order
    in_order = ticks[sequence]
    previous = 0
    for lo in range(0, len(sequence), EVENT_CHUNK):
        chunk = in_order[lo : lo + EVENT_CHUNK]
        deltas = np.diff(chunk, prepend=previous)
        for i, delta in zip(sequence[lo : lo + EVENT_CHUNK].tolist(), deltas.tolist(), strict=True):
            yield make(i, delta)
        previous = chunk[-1]


def _text(label: str) -> str:
    return label.encode("latin-1", "replace").decode("latin-1")


def _conductor(stream: MotorStream, grid) -> Iterator:
    tick_map, tempos, meters = grid
    marks = stream.markers
    ticks = np.concatenate(
        [
            np.array([t for t, _ in tempos], dtype=np.int64),
            np.array([t for t, _, _ in meters], dtype=np.int64),
            tick_map.to_ticks([m.time for m in marks]),
        ]
    )
    kinds = np.repeat([0, 1, 2], [len(tempos), len(meters), len(marks)])
    first_meter, first_mark = len(tempos), len(tempos) + len(meters)

    def make(i: int, delta: int) -> mido.MetaMessage:
        if i < first_meter:
            return mido.MetaMessage("set_tempo", tempo=int(tempos[i][1]), time=delta)
        if i < first_mark:
            _, n, d = meters[i - first_meter]
            return mido.MetaMessage("time_signature", numerator=n, denominator=d, time=delta)
        return mido.MetaMessage("marker", text=_text(marks[i - first_mark].label), time=delta)

    return _in_order(ticks, kinds, make)


def _notes(stream: MotorStream, tick_map: TickMap, options: MidiOptions) -> Iterator:
    """A note_on and a note_off per impact, from the onset columns."""
    onsets = stream.onsets
    if not len(onsets):
        return iter(())
    by_time = np.argsort(onsets.times, kind="stable")
    times = onsets.times[by_time]
    on = tick_map.to_ticks(times)
    off = tick_map.to_ticks(times + NOTE_SECONDS)
    by_drum = dict(options.drum_notes)
    per_owner = np.array([by_drum.get(o[3] or "", options.note) for o in onsets.owners])
    notes = per_owner[onsets.owner[by_time]]
    # A note is cut short where the next impact on the same GM note comes sooner.
    for number in np.unique(notes):
        same = np.flatnonzero(notes == number)
        off[same[:-1]] = np.minimum(off[same[:-1]], on[same[1:]])
    velocity = options.velocity(onsets.speeds[by_time])
    ch = options.channel - 1
    # Event 2i is impact i's note_on, 2i + 1 its note_off: ordering by index keeps
    # on_i ≤ off_i ≤ on_(i+1) even when they share a tick.
    ticks = np.column_stack([on, off]).ravel()

    def make(i: int, delta: int) -> mido.Message:
        j = i // 2
        if i % 2:
            return mido.Message("note_off", channel=ch, note=int(notes[j]), velocity=0, time=delta)
        return mido.Message(
            "note_on", channel=ch, note=int(notes[j]), velocity=int(velocity[j]), time=delta
        )

    return _in_order(ticks, np.arange(len(ticks)), make)


def _angle_cc(stream: MotorStream, tick_map: TickMap, options: MidiOptions) -> Iterator:
    """The angle on 0..127 over the controller's joint range, sent when it changes.

    Read block by block: every ``step``-th sample, ``step`` = rate / cc_rate.
    """
    c = stream.controller
    step = max(1, round(stream.rate / options.cc_rate))
    ch, control = options.channel - 1, options.angle_cc
    last_value, last_tick = -1, 0
    for block in stream.blocks():
        first = -(-block.start // step) * step  # the block's first multiple of step
        samples = np.arange(first, block.stop, step)
        angles = block.angles[samples - block.start]
        values = np.clip(
            np.rint(127 * (angles - c.min_angle) / (c.max_angle - c.min_angle)), 0, 127
        )
        keep = values != np.concatenate([[last_value], values[:-1]])
        if not keep.any():
            continue
        ticks = tick_map.to_ticks(samples[keep] / stream.rate)
        deltas = np.diff(ticks, prepend=last_tick)
        for delta, value in zip(deltas.tolist(), values[keep].astype(int).tolist(), strict=True):
            yield mido.Message(
                "control_change", channel=ch, control=control, value=value, time=delta
            )
        last_value, last_tick = values[-1], int(ticks[-1])


def _tracks(stream: MotorStream, options: MidiOptions) -> list[Iterator]:
    """The file's tracks, each a lazy sequence of messages with delta times."""
    grid = tempo_grid(stream.tempo_map, options)
    tick_map = grid[0]
    drums = "drums" if options.drum_notes else "snare"
    tracks = [
        _track(_conductor(stream, grid), _text(stream.name)),
        _track(_notes(stream, tick_map, options), drums),
    ]
    if options.angle_cc is not None:
        tracks.append(_track(_angle_cc(stream, tick_map, options), "stick angle"))
    return tracks


def build_midi(stream: MotorStream, options: MidiOptions | None = None) -> mido.MidiFile:
    """The preview of ``stream`` as a mido.MidiFile (type 1), every message in memory."""
    options = options or MidiOptions()
    midi = mido.MidiFile(type=1, ticks_per_beat=options.ppq)
    for messages in _tracks(stream, options):
        track = mido.MidiTrack(messages)
        track.append(mido.MetaMessage("end_of_track", time=0))
        midi.tracks.append(track)
    return midi


def write_midi(stream: MotorStream, handle: IO[bytes], options: MidiOptions) -> None:
    """The preview as ``build_midi(...).save`` writes it, one track at a time.

    mido's own track writer encodes each track from its lazy messages, so
    only one track's bytes (a few bytes per event) are ever held, not the
    messages of the whole piece.
    """
    tracks = _tracks(stream, options)
    write_chunk(handle, b"MThd", struct.pack(">hhh", 1, len(tracks), options.ppq))
    with meta_charset("latin1"):  # mido.MidiFile's default charset
        for messages in tracks:
            write_track(handle, messages)


def save(stream: MotorStream, filename=None, file=None, options: MidiOptions | None = None):
    """Write the preview to ``filename`` (atomically) or to a binary ``file`` object."""
    options = options or MidiOptions()
    if file is not None:
        write_midi(stream, file, options)
        return
    if not isinstance(filename, (str, os.PathLike)):
        raise ParameterError("save() needs a filename or a file object")
    with atomic_write(filename, "wb") as handle:
        write_midi(stream, handle, options)


@register(
    "midi",
    ".mid",
    "MIDI preview: a drum note per impact on the score's tempo and meters",
    options=tuple(
        f"midi_{key}"
        for key in ("note", "channel", "ppq", "soft", "loud", "cc", "cc_rate", "ramp_step")
    ),
)
def write(stream: MotorStream, path, options: dict) -> None:
    save(stream, path, options=MidiOptions.from_options(options))
