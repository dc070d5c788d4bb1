"""Kit sounds: each drum on its GM note (channel 10) in the MIDI preview, each in
its own voice in the audio, louder and brighter with impact speed."""

import io

import mido
import numpy as np
import pytest
import soundfile as sf
from test_audio import detect_onsets

from drumc.controller import Controller
from drumc.kit import VOICES
from drumc.lang.resolve import find_orchestra, load_orchestra
from drumc.render.kit_audio import write_kit
from drumc.render.midi import MidiOptions, build_midi, kit_notes
from drumc.render.voices import SPECS
from drumc.stream import MotorStream, Onset

KIT = load_orchestra(find_orchestra("kit", None)).kit
RATE = 44100


def _stream(hits) -> MotorStream:
    """A kit-wide stream of (time, speed, drum) impacts."""
    onsets = tuple(Onset(t, v, i, "single", arm="R", drum=d) for i, (t, v, d) in enumerate(hits))
    end = max(t for t, _, _ in hits) + 0.5
    return MotorStream("k", np.zeros(int(end * 1000)), onsets, (), Controller())


def _audio(hits, seed=0) -> np.ndarray:
    buffer = io.BytesIO()
    write_kit(
        _stream(hits), buffer, {"audio_rate": RATE, "audio_format": "FLOAT", "seed": seed}, KIT
    )
    buffer.seek(0)
    return sf.read(buffer, dtype="float64")[0]


def test_every_voice_has_a_row():
    assert set(VOICES) == set(SPECS) | {"snare"}


def test_midi_puts_each_drum_on_its_gm_note_on_channel_10():
    hits = [(0.5, 5.0, "hihat"), (0.5, 8.0, "kick"), (1.0, 5.0, "snare"), (1.25, 2.0, "crash")]
    midi = build_midi(_stream(hits), MidiOptions(drum_notes=kit_notes(KIT)))
    midi = mido.MidiFile(file=io.BytesIO(_bytes(midi)))
    ons = [m for m in midi.tracks[1] if m.type == "note_on"]
    assert sorted(m.note for m in ons) == sorted([42, 36, 38, 49])
    assert {m.channel for m in ons} == {9}  # mido counts channels from 0: GM channel 10
    seconds, out = 0.0, []
    for message in mido.merge_tracks(midi.tracks):
        seconds += mido.tick2second(message.time, midi.ticks_per_beat, _tempo(message, midi))
        if message.type == "note_on":
            out.append((round(seconds, 3), message.note))
    assert sorted(out) == sorted([(0.5, 42), (0.5, 36), (1.0, 38), (1.25, 49)])


def _bytes(midi) -> bytes:
    buffer = io.BytesIO()
    midi.save(file=buffer)
    return buffer.getvalue()


def _tempo(message, midi, state={"tempo": 500000}):  # noqa: B006 - running tempo
    if message.type == "set_tempo":
        state["tempo"] = message.tempo
    return state["tempo"]


def _centroid(x: np.ndarray) -> float:
    # Hann-windowed: a ringing drum cut off at the window's end would leak everywhere.
    spectrum = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    freqs = np.fft.rfftfreq(len(x), 1 / RATE)
    return float((freqs * spectrum).sum() / spectrum.sum())


def _one(drum: str, speed: float = 6.0) -> np.ndarray:
    x = _audio([(0.1, speed, drum)])
    return x[int(0.1 * RATE) : int(0.4 * RATE)]


def test_voices_order_by_brightness():
    c = {d: _centroid(_one(d)) for d in ("kick", "tom_floor", "tom_hi", "snare", "hihat", "crash")}
    assert c["kick"] < c["tom_floor"] < c["tom_hi"] < c["snare"] < c["hihat"]
    assert c["kick"] < 300 and c["hihat"] > 3000 and c["crash"] > c["snare"]


def test_open_hihat_rings_longer_than_closed():
    def tail(d):
        x = _one(d)
        return np.sqrt(np.mean(x[int(0.15 * RATE) :] ** 2)) / np.abs(x).max()

    assert tail("hihat_open") > 5 * tail("hihat")


def test_onsets_land_where_the_impacts_are():
    hits = [(0.2, 6.0, "kick"), (0.7, 6.0, "snare"), (1.2, 6.0, "hihat"), (1.7, 6.0, "tom_hi")]
    found = detect_onsets(_audio(hits).astype(np.float32), RATE)
    # Each impact is detected within 3 ms, and nothing before the first one (a low tom's
    # ringing waveform can re-trigger this 1 ms-frame detector later in its tail).
    assert found[0] == pytest.approx(0.2, abs=0.003)
    for t, _, _ in hits:
        assert np.min(np.abs(found - t)) < 0.003


@pytest.mark.parametrize("drum", ["snare", "tom_hi", "hihat", "ride"])
def test_faster_impacts_are_louder_and_brighter(drum):
    soft, loud = _one(drum, 2.0), _one(drum, 20.0)
    assert np.abs(loud).max() > 3 * np.abs(soft).max()
    assert _centroid(loud) > _centroid(soft)


def test_same_seed_same_samples():
    hits = [(0.1, 5.0, "crash"), (0.3, 5.0, "snare")]
    assert np.array_equal(_audio(hits, 3), _audio(hits, 3))


def test_blocks_rendered_ahead_give_the_file_of_one_pass(tmp_path):
    from drumc.render.audio import write_rendered

    rng = np.random.default_rng(3)
    signal = (0.5 * rng.standard_normal(10_007)).astype(np.float32)  # some samples clip
    calls = []

    def render(b0, b1):
        calls.append((b0, b1))
        return signal[b0:b1].copy()

    report = write_rendered(tmp_path / "a.wav", render, len(signal), 8000, "PCM_16", 1000, None)
    sf.write(tmp_path / "b.wav", np.clip(signal, -1, 1), 8000, subtype="PCM_16")
    assert (tmp_path / "a.wav").read_bytes() == (tmp_path / "b.wav").read_bytes()
    assert sorted(calls) == [(b, min(b + 1000, 10_007)) for b in range(0, 10_007, 1000)]
    assert report.clipped == int(np.count_nonzero(np.abs(signal) > 1))


def test_a_block_that_fails_stops_the_write(tmp_path):
    from drumc.render.audio import write_rendered

    def render(b0, b1):
        if b0 >= 3000:
            raise RuntimeError("boom")
        return np.zeros(b1 - b0, dtype=np.float32)

    with pytest.raises(RuntimeError, match="boom"):
        write_rendered(tmp_path / "a.wav", render, 10_000, 8000, "PCM_16", 1000, None)
    assert not (tmp_path / "a.wav").exists()
