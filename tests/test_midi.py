"""MIDI preview read back with mido: onsets to one tick, tempo and meters, velocity."""

import io
import math
from pathlib import Path

import mido
import numpy as np
import pytest

from drumc.controller import Controller
from drumc.errors import ParameterError
from drumc.render import midi
from drumc.render.midi import MidiOptions, VelocityCurve
from drumc.stream import Marker, MotorStream, Onset
from drumc.timing import MeterChange, TempoMap, TempoPoint


def _stream(times, speeds=None, tempo_map=None, markers=(), angles=None):
    speeds = speeds if speeds is not None else [3.0] * len(times)
    onsets = tuple(
        Onset(t, v, i, "single") for i, (t, v) in enumerate(zip(times, speeds, strict=True))
    )
    n = int(math.ceil((max(times, default=0) + 1) * 1000))
    angles = np.zeros(n) if angles is None else angles
    return MotorStream("piece", angles, onsets, markers, Controller(), tempo_map)


def _read(stream, options=None):
    buffer = io.BytesIO()
    midi.save(stream, file=buffer, options=options)
    buffer.seek(0)
    return mido.MidiFile(file=buffer)


def _absolute(file: mido.MidiFile):
    """(seconds, message) for every message, summing mido's own tick2second deltas."""
    now, out = 0.0, []
    for msg in file:  # mido applies every set_tempo while merging the tracks
        now += msg.time
        out.append((now, msg))
    return out


def _tick_seconds(file, at_seconds):
    """Length of one tick at a given time, from the file's own tempo events."""
    changes = [(t, m.tempo) for t, m in _absolute(file) if m.type == "set_tempo"]
    times = np.array([t for t, _ in changes])
    i = np.searchsorted(times, np.asarray(at_seconds) + 1e-12, side="right") - 1
    tempo = np.where(i >= 0, np.array([us for _, us in changes])[np.maximum(i, 0)], 500000)
    return tempo / file.ticks_per_beat / 1e6


def _note_on_times(file):
    return np.array([t for t, m in _absolute(file) if m.type == "note_on"])


def _track_ticks(track, kind):
    now, out = 0, []
    for msg in track:
        now += msg.time
        if msg.type == kind:
            out.append((now, msg))
    return out


RAMPED = TempoMap(
    [
        TempoPoint(0.0, 72.0),
        TempoPoint(8.0, 72.0, ramp_to=96.0, until=24.0),
        TempoPoint(40.0, 50.0),
    ],
    [MeterChange(1, 4, 4), MeterChange(3, 3, 4), MeterChange(7, 7, 8)],
)


@pytest.mark.parametrize(
    "tempo_map",
    [
        None,
        RAMPED,
        TempoMap(origin=2.5),
        TempoMap([TempoPoint(0.0, 90.0)], origin=31.7),
        TempoMap([TempoPoint(0.0, 90.0)], origin=-1.3),
    ],
    ids=["default", "ramps", "origin", "long-origin", "negative-origin"],
)
def test_read_back_gives_onsets_to_one_tick(tempo_map):
    rng = np.random.default_rng(3)
    times = np.sort(rng.uniform(0, 60, 300))
    file = _read(_stream(times, tempo_map=tempo_map))
    back = _note_on_times(file)
    assert len(back) == len(times)
    assert np.all(np.abs(back - times) <= _tick_seconds(file, times) * 1.0001)


def test_metric_positions_land_on_ticks():
    beats = np.array([0.0, 1.0, 8.0, 9.5, 16.0, 24.0, 30.0])  # across the ramp and after
    file = _read(_stream(RAMPED.seconds(beats), tempo_map=RAMPED))
    ticks = np.array([t for t, _ in _track_ticks(file.tracks[1], "note_on")])
    assert np.all(np.abs(ticks - beats * midi.PPQ) <= 1)


def test_tempo_and_meter_events():
    file = _read(_stream([1.0], tempo_map=RAMPED))
    tempos = [
        (t / midi.PPQ, mido.tempo2bpm(m.tempo))
        for t, m in _track_ticks(file.tracks[0], "set_tempo")
    ]
    meters = [
        (t / midi.PPQ, m.numerator, m.denominator)
        for t, m in _track_ticks(file.tracks[0], "time_signature")
    ]
    # Bars 1-2 in 4/4 (8 beats), bars 3-6 in 3/4 (12 beats) -> 7/8 at beat 20.
    assert meters == [(0.0, 4, 4), (8.0, 3, 4), (20.0, 7, 8)]
    assert tempos[0] == (0.0, pytest.approx(72.0, abs=1e-3))
    assert tempos[-1] == (40.0, pytest.approx(50.0, abs=1e-3))
    ramp = [(b, bpm) for b, bpm in tempos if 8 <= b < 24]
    assert len(ramp) == 128  # one step per 1/8 beat over 16 beats
    assert all(72 < bpm < 96 for _, bpm in ramp) and np.all(np.diff([x for _, x in ramp]) > 0)
    assert tempos[len(ramp) + 1] == (24.0, pytest.approx(96.0, abs=1e-3))
    # The stepped ramp keeps the clock: beat 24 at the score's time to within a tick.
    end = [t for t, m in _absolute(file) if m.type == "set_tempo"][len(ramp) + 1]
    assert end == pytest.approx(RAMPED.seconds(24.0), abs=60 / 96 / midi.PPQ)


def _signatures(file):
    return [
        (t, m.numerator, m.denominator) for t, m in _track_ticks(file.tracks[0], "time_signature")
    ]


def test_pickup_keeps_bar_one_on_a_bar_line():
    tempo_map = TempoMap([TempoPoint(0.0, 60.0)], origin=2.5)
    file = _read(_stream([0.5, 2.5, 3.5], tempo_map=tempo_map))
    # 2.5 s at 60 bpm is 2.5 quarters: one 2/4 pickup bar, then the score's 4/4 bar 1.
    assert _signatures(file) == [(0, 2, 4), (2 * midi.PPQ, 4, 4)]
    tempos = [m.tempo for _, m in _track_ticks(file.tracks[0], "set_tempo")]
    assert tempos == [1250000, 1000000]  # 2 beats in 2.5 s, then 60 bpm
    np.testing.assert_allclose(_note_on_times(file), [0.5, 2.5, 3.5], atol=1e-3)


def test_long_free_prelude_keeps_the_score_tempo_and_fine_ticks():
    # Alive's shape: 30 s of free time, then bar 1 at 84 bpm in 3/4.
    tempo_map = TempoMap([TempoPoint(0.0, 84.0)], [MeterChange(1, 3, 4)], origin=30.0)
    times = [0.0123, 7.3217, 29.9994, 30.0, 30.0 + 60 / 84]
    file = _read(_stream(times, tempo_map=tempo_map))
    assert _signatures(file) == [(0, 42, 4), (42 * midi.PPQ, 3, 4)]  # 30 s = 42 quarters at 84
    first = [m.tempo for _, m in _track_ticks(file.tracks[0], "set_tempo")][0]
    assert first == round(30e6 / 42)  # exactly 84 bpm here
    # One tick is 0.74 ms, not the 7.8 ms of a single 4/4 bar stretched over 30 s.
    np.testing.assert_allclose(_note_on_times(file), times, atol=0.5 * 60 / 84 / midi.PPQ + 1e-9)


def test_very_long_prelude_splits_into_equal_pickup_bars():
    tempo_map = TempoMap([TempoPoint(0.0, 60.0)], origin=200.0)
    file = _read(_stream([199.0, 200.0], tempo_map=tempo_map))
    # 200 quarters at 60 bpm: 4 bars of 50/4 (no bar longer than PICKUP_MAX_BEATS).
    assert _signatures(file) == [(0, 50, 4), (200 * midi.PPQ, 4, 4)]
    np.testing.assert_allclose(_note_on_times(file), [199.0, 200.0], atol=1e-3)


def test_no_tempo_map_means_120_bpm_in_4_4():
    file = _read(_stream([0.5, 1.0]))
    assert [m.tempo for _, m in _track_ticks(file.tracks[0], "set_tempo")] == [500000]
    sig = [(m.numerator, m.denominator) for _, m in _track_ticks(file.tracks[0], "time_signature")]
    assert sig == [(4, 4)]
    assert [t for t, _ in _track_ticks(file.tracks[1], "note_on")] == [960, 1920]


def test_velocity_curve():
    curve = VelocityCurve(soft=0.5, loud=8.0)
    # The geometric mean of soft and loud is the middle: 1 + 63 = 64.
    np.testing.assert_array_equal(curve([0.1, 0.5, 2.0, 8.0, 100.0]), [1, 1, 64, 127, 127])
    assert np.all(np.diff(curve(np.geomspace(0.5, 8.0, 50))) >= 0)
    with pytest.raises(ParameterError, match="0 < soft < loud"):
        VelocityCurve(soft=2.0, loud=1.0)


def test_notes_carry_velocity_note_and_channel():
    file = _read(_stream([0.1, 0.2, 0.3], speeds=[0.3, 2.0, 12.0]), MidiOptions(note=40))
    ons = [m for _, m in _track_ticks(file.tracks[1], "note_on")]
    assert [m.velocity for m in ons] == [1, 53, 102]  # 1 + 126·ln(v/0.3)/ln(100): 52.9, 101.9
    assert {(m.note, m.channel) for m in ons} == {(40, 9)}
    assert len(_track_ticks(file.tracks[1], "note_off")) == 3


def test_close_impacts_keep_note_order():
    # Two impacts inside one tick, then a buzz: every note_on is followed by its note_off.
    file = _read(_stream([0.1, 0.1000001, 0.103, 0.106]))
    kinds = [m.type for m in file.tracks[1] if m.type in ("note_on", "note_off")]
    assert kinds == ["note_on", "note_off"] * 4


def test_markers_at_note_starts():
    markers = (Marker(0.25, "gravity_f", "note", 0), Marker(1.25, "prep", "prep", None))
    file = _read(_stream([0.3], markers=markers))
    found = [(t, m.text) for t, m in _absolute(file) if m.type == "marker"]
    assert [text for _, text in found] == ["gravity_f", "prep"]
    np.testing.assert_allclose([t for t, _ in found], [0.25, 1.25], atol=0.001)


def test_angle_controller_track():
    c = Controller()
    angles = np.linspace(c.min_angle, c.max_angle, 2001)  # sample 2000 is sent (every 10th)
    stream = _stream([0.5], angles=angles)
    file = _read(stream, MidiOptions(angle_cc=16, cc_rate=100))
    assert len(file.tracks) == 3
    ccs = [(t, m) for t, m in _absolute(file) if m.type == "control_change"]
    assert {m.control for _, m in ccs} == {16}
    assert ccs[0][1].value == 0 and ccs[-1][1].value == 127
    span = c.max_angle - c.min_angle
    for t, m in ccs:
        expected = 127 * (np.interp(t, stream.times, angles) - c.min_angle) / span
        assert abs(m.value - expected) <= 1.5


def test_bytes_are_deterministic_and_saved_atomically(tmp_path):
    stream = _stream([0.1, 0.5, 0.9], tempo_map=RAMPED)
    a, b = io.BytesIO(), io.BytesIO()
    midi.save(stream, file=a)
    midi.save(stream, file=b)
    assert a.getvalue() == b.getvalue()
    path = tmp_path / "piece.mid"
    midi.write(stream, path, {"midi_note": 38})
    assert path.read_bytes() == a.getvalue()
    assert [p.name for p in tmp_path.iterdir()] == ["piece.mid"]


@pytest.mark.parametrize(
    "options, match",
    [
        ({"midi_channel": 17}, "channel must be an integer in 1..16"),
        ({"midi_note": 128}, "note must be an integer in 0..127"),
        ({"midi_cc": 120}, "controller must be an integer in 0..119"),
        ({"midi_soft": 0}, "0 < soft < loud"),
        ({"midi_loud": "loud"}, "loud speed must be a number"),
        ({"midi_cc_rate": "fast"}, "cc rate must be a number"),
    ],
)
def test_bad_options(options, match):
    with pytest.raises(ParameterError, match=match):
        MidiOptions.from_options(options)


def test_compiled_score_reads_back_on_its_beats():
    from drumc.compiler import compile_file_full

    examples = Path(__file__).resolve().parent.parent / "scores" / "examples"
    compilation = compile_file_full(examples / "tempo_ramp.drum")
    stream = compilation.stream
    file = _read(stream)
    back = _note_on_times(file)
    times = np.sort([o.time for o in stream.onsets])
    assert len(back) == len(times)
    assert np.all(np.abs(back - times) <= _tick_seconds(file, times) * 1.0001)
    # Bar 1 is at the score's origin, the end of the file's pickup bar (its first
    # tempo lasts exactly that long).  A metric note is anchored on its first impact,
    # so that impact's note_on sits on the note's beat after the pickup, within the
    # half control tick (0.5 ms) a hit may land from its beat, plus one MIDI tick.
    origin = compilation.program.tempo_map.origin
    assert origin == 0.5
    pickup_us = next(m.tempo for m in file.tracks[0] if m.type == "set_tempo")
    origin_tick = origin * 1e6 / pickup_us * midi.PPQ
    assert origin_tick == pytest.approx(round(origin_tick), abs=1e-6)
    notes = {n.index: n for n in compilation.program.notes}
    onsets = sorted(stream.onsets, key=lambda o: o.time)
    ticks = [t for t, _ in _track_ticks(file.tracks[1], "note_on")]
    tick_ms = _tick_seconds(file, [o.time for o in onsets]) * 1000
    first_hit = set()
    checked = 0
    for tick, onset, ms in zip(ticks, onsets, tick_ms, strict=True):
        note = notes[onset.note]
        if onset.note in first_hit or note.beats is None:
            continue
        first_hit.add(onset.note)
        assert note.anchor == "impact"
        assert abs(tick - (origin_tick + note.beats * midi.PPQ)) <= 1 + 0.5 / ms
        checked += 1
    assert checked >= 10


def test_tempo_too_slow_for_midi_is_a_parameter_error():
    stream = _stream([1.0], tempo_map=TempoMap([TempoPoint(0.0, 2.0)]))
    with pytest.raises(ParameterError, match="cannot hold a tempo of 2 bpm"):
        _read(stream)


def test_streamed_file_is_byte_for_byte_what_mido_saves_of_the_whole_file():
    # Three blocks of the stream (2 · 65 536 + a tail), a cc step (7) that does not
    # divide the block size, impacts sharing ticks, markers on the same ticks.
    rng = np.random.default_rng(5)
    c = Controller()
    n = 2 * (1 << 16) + 4321
    angles = np.clip(np.cumsum(rng.normal(0, 0.01, n)), c.min_angle, c.max_angle)
    times = np.sort(rng.uniform(0, n / 1000 - 1, 300))
    times[10] = times[11]  # two impacts on one tick
    markers = tuple(Marker(round(t, 3), f"n{i}", "note", i) for i, t in enumerate(times))
    stream = _stream(
        times, speeds=rng.uniform(0.5, 30, 300), markers=markers, angles=angles, tempo_map=RAMPED
    )
    options = MidiOptions(angle_cc=7, cc_rate=1000 / 7)
    whole = io.BytesIO()
    midi.build_midi(stream, options).save(file=whole)
    streamed = io.BytesIO()
    midi.save(stream, file=streamed, options=options)
    assert streamed.getvalue() == whole.getvalue()
    # The cc track against the whole array read every 7th sample, sent on each change.
    values = np.clip(
        np.rint(127 * (angles[::7] - c.min_angle) / (c.max_angle - c.min_angle)), 0, 127
    )
    changes = np.concatenate([[True], values[1:] != values[:-1]])
    got = [
        m.value
        for m in mido.MidiFile(file=io.BytesIO(whole.getvalue())).tracks[2]
        if m.type == "control_change"
    ]
    assert got == values[changes].astype(int).tolist()


def test_events_converted_in_chunks_give_the_same_bytes(monkeypatch):
    # 300 impacts (600 note events, some sharing ticks) and 300 markers, in chunks of 7
    # events against one chunk holding them all.
    rng = np.random.default_rng(8)
    times = np.sort(rng.uniform(0, 30, 300))
    times[20] = times[21]
    markers = tuple(Marker(round(t, 3), f"n{i}", "note", i) for i, t in enumerate(times))
    stream = _stream(times, speeds=rng.uniform(0.5, 30, 300), markers=markers, tempo_map=RAMPED)
    monkeypatch.setattr(midi, "EVENT_CHUNK", 10**6)
    whole = io.BytesIO()
    midi.save(stream, file=whole)
    monkeypatch.setattr(midi, "EVENT_CHUNK", 7)
    chunked = io.BytesIO()
    midi.save(stream, file=chunked)
    assert chunked.getvalue() == whole.getvalue()
    assert len(_note_on_times(mido.MidiFile(file=io.BytesIO(whole.getvalue())))) == 300
