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

import dataclasses
import io
import math
import os
import struct
from dataclasses import dataclass

import mido
import numpy as np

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


def _track(events: list[tuple[int, int, mido.Message]], name: str) -> mido.MidiTrack:
    """Absolute (tick, order, message) events → a track with delta times."""
    track = mido.MidiTrack([mido.MetaMessage("track_name", name=name, time=0)])
    now = 0
    for tick, _, msg in sorted(events, key=lambda e: (e[0], e[1])):
        msg.time = int(tick - now)  # each event owns its message; copy() would re-validate it
        track.append(msg)
        now = tick
    track.append(mido.MetaMessage("end_of_track", time=0))
    return track


def _text(label: str) -> str:
    return label.encode("latin-1", "replace").decode("latin-1")


def _conductor(stream: MotorStream, grid) -> list:
    tick_map, tempos, meters = grid
    events = [(t, 0, mido.MetaMessage("set_tempo", tempo=int(us))) for t, us in tempos]
    for t, n, d in meters:
        events.append((t, 1, mido.MetaMessage("time_signature", numerator=n, denominator=d)))
    marks = list(stream.markers)
    for tick, m in zip(tick_map.to_ticks([m.time for m in marks]), marks, strict=True):
        events.append((int(tick), 2, mido.MetaMessage("marker", text=_text(m.label))))
    return events


@dataclass(frozen=True)
class ChannelEvents:
    """A track's channel messages as columns, in the order they were made: absolute
    tick, tie-break order among equal ticks, status byte and the two data bytes."""

    tick: np.ndarray
    order: np.ndarray
    status: np.ndarray
    data1: np.ndarray
    data2: np.ndarray

    def sorted(self) -> ChannelEvents:
        """By (tick, order), equal keys kept in the order made (as a stable sort)."""
        i = np.lexsort((self.order, self.tick))
        return ChannelEvents(*(np.asarray(c)[i] for c in dataclasses.astuple(self)))


def _events(tick, order, status, data1, data2) -> ChannelEvents:
    columns = (tick, order, status, data1, data2)
    return ChannelEvents(*(np.asarray(c, dtype=np.int64).reshape(-1) for c in columns))


def _notes(stream: MotorStream, tick_map: TickMap, options: MidiOptions) -> ChannelEvents:
    onsets = stream.onsets
    order = np.argsort(onsets.times, kind="stable")  # as sorted() by time
    times = onsets.times[order]
    on = tick_map.to_ticks(times)
    off = tick_map.to_ticks(times + NOTE_SECONDS)
    by_drum = dict(options.drum_notes)
    # An owner is (stroke, span, arm, drum, head).
    drums = [onsets.owners[i][3] for i in onsets.owner[order].tolist()]
    notes = np.array([by_drum.get(d or "", options.note) for d in drums], dtype=np.int64)
    # A note is cut short where the next impact on the same GM note comes sooner.
    for number in np.unique(notes):
        same = np.flatnonzero(notes == number)
        off[same[:-1]] = np.minimum(off[same[:-1]], on[same[1:]])
    velocity = options.velocity(onsets.speeds[order])
    ch = options.channel - 1
    k = np.arange(len(times))
    # Each note on, then its note off; ordering key 2i / 2i + 1 keeps
    # on_i ≤ off_i ≤ on_(i+1) even when they share a tick.
    return _events(
        np.column_stack([on, off]),
        np.column_stack([2 * k, 2 * k + 1]),
        np.column_stack([np.full(len(k), 0x90 | ch), np.full(len(k), 0x80 | ch)]),
        np.column_stack([notes, notes]),
        np.column_stack([velocity, np.zeros_like(k)]),
    )


def _angle_cc(stream: MotorStream, tick_map: TickMap, options: MidiOptions) -> ChannelEvents:
    """The angle on 0..127 over the controller's joint range, sent when it changes."""
    c = stream.controller
    step = max(1, round(stream.rate / options.cc_rate))
    angles = np.asarray(stream.angles[::step], dtype=float)
    values = np.clip(np.rint(127 * (angles - c.min_angle) / (c.max_angle - c.min_angle)), 0, 127)
    keep = np.ones(len(values), dtype=bool)
    keep[1:] = values[1:] != values[:-1]
    ticks = tick_map.to_ticks(np.flatnonzero(keep) * step / stream.rate)
    n = len(ticks)
    status = np.full(n, 0xB0 | (options.channel - 1))
    return _events(ticks, np.zeros(n), status, np.full(n, options.angle_cc), values[keep])


def _channel_tracks(stream: MotorStream, tick_map: TickMap, options: MidiOptions) -> list:
    """(name, ChannelEvents) of the tracks after the conductor."""
    tracks = [("drums" if options.drum_notes else "snare", _notes(stream, tick_map, options))]
    if options.angle_cc is not None:
        tracks.append(("stick angle", _angle_cc(stream, tick_map, options)))
    return tracks


def _messages(events: ChannelEvents) -> list[tuple[int, int, mido.Message]]:
    rows = zip(*(c.tolist() for c in dataclasses.astuple(events)), strict=True)
    return [(t, o, mido.Message.from_bytes([s, a, b])) for t, o, s, a, b in rows]


def build_midi(stream: MotorStream, options: MidiOptions | None = None) -> mido.MidiFile:
    """The preview of ``stream`` as a mido.MidiFile (type 1)."""
    options = options or MidiOptions()
    grid = tempo_grid(stream.tempo_map, options)
    midi = mido.MidiFile(type=1, ticks_per_beat=options.ppq)
    midi.tracks.append(_track(_conductor(stream, grid), _text(stream.name)))
    for name, events in _channel_tracks(stream, grid[0], options):
        midi.tracks.append(_track(_messages(events), name))
    return midi


def midi_bytes(stream: MotorStream, options: MidiOptions | None = None) -> bytes:
    """The bytes ``build_midi(stream, options).save()`` writes, the channel tracks
    encoded by array operations (thousands of mido messages cost tens of ms)."""
    options = options or MidiOptions()
    grid = tempo_grid(stream.tempo_map, options)
    conductor = io.BytesIO()
    # mido's own track writer for the conductor (a few meta events).
    mido.midifiles.midifiles.write_track(
        conductor, _track(_conductor(stream, grid), _text(stream.name))
    )
    chunks = [conductor.getvalue()]
    for name, events in _channel_tracks(stream, grid[0], options):
        chunks.append(_chunk(b"MTrk", _channel_track(events, name)))
    header = _chunk(b"MThd", struct.pack(">hhh", 1, len(chunks), options.ppq))
    return header + b"".join(chunks)


def _chunk(name: bytes, data: bytes) -> bytes:
    return name + struct.pack(">L", len(data)) + data


def _channel_track(events: ChannelEvents, name: str) -> bytes:
    """A track's data as mido writes it: the name, then delta-timed channel messages with
    running status (the status byte left out when it repeats), then end of track."""
    head = bytes([0, *mido.MetaMessage("track_name", name=name).bytes()])
    e = events.sorted()
    delta = np.diff(e.tick, prepend=0)
    if len(delta) and delta.min() < 0:
        raise ValueError("message time must be non-negative in MIDI file")
    repeated = np.zeros(len(delta), dtype=bool)
    repeated[1:] = e.status[1:] == e.status[:-1]
    vlq, used = _varlen(delta)
    values = np.column_stack([vlq, e.status, e.data1, e.data2])
    keep = np.column_stack([used, ~repeated, np.ones((len(delta), 2), dtype=bool)])
    return head + values[keep].astype(np.uint8).tobytes() + b"\x00\xff\x2f\x00"


def _varlen(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, w) bytes of MIDI variable-length numbers of values (n,) >= 0, big-endian
    7-bit groups with the high bit on all but the last, and which of them are used."""
    groups = 1
    while len(values) and (values >> (7 * groups)).any():
        groups += 1
    shifts = 7 * np.arange(groups - 1, -1, -1)
    parts = (values[:, None] >> shifts) & 0x7F | np.where(shifts > 0, 0x80, 0)
    return parts, ((values[:, None] >> shifts) > 0) | (shifts == 0)


def save(stream: MotorStream, filename=None, file=None, options: MidiOptions | None = None):
    """Write the preview to ``filename`` (atomically) or to a binary ``file`` object."""
    data = midi_bytes(stream, options)
    if file is not None:
        file.write(data)
        return
    if not isinstance(filename, (str, os.PathLike)):
        raise ParameterError("save() needs a filename or a file object")
    with atomic_write(filename, "wb") as handle:
        handle.write(data)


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
