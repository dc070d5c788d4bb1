"""Onset audio: placement checked by an independent detector, dynamics, determinism."""

import concurrent.futures
import io
import warnings
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from scipy.signal import correlate, resample_poly

from drumc.controller import Controller
from drumc.errors import ParameterError
from drumc.render import audio
from drumc.render.audio import ClipWarning, render_onsets, write_wav
from drumc.stream import MotorStream, Onset

RATE = 44100


def detect_onsets(x: np.ndarray, rate: int, hop_s: float = 0.00025) -> np.ndarray:
    """Energy-envelope detector: where a short frame is far louder than the recent past.

    Frames of 1 ms every ``hop_s``; an onset is a frame whose energy exceeds
    4x (6 dB) the mean frame energy of the preceding 10 ms.  Reported at the
    end of the first such frame; detections closer than 20 ms are merged.
    """
    hop, frame = int(hop_s * rate), int(0.001 * rate)
    n = (len(x) - frame) // hop
    idx = np.arange(n)[:, None] * hop + np.arange(frame)[None, :]
    energy = np.mean(x[idx].astype(float) ** 2, axis=1) + 1e-12
    past = int(0.010 / hop_s)
    padded = np.concatenate([np.full(past, 1e-12), energy])
    recent = np.lib.stride_tricks.sliding_window_view(padded, past)[: len(energy)].mean(axis=1)
    rise = (energy > 4 * recent) & (energy > 1e-10)
    found = []
    for s in np.flatnonzero(rise):
        t = (s * hop + frame) / rate
        if not found or t - found[-1] > 0.02:
            found.append(t)
    return np.array(found)


def test_detector_finds_rendered_onsets_within_2ms():
    rng = np.random.default_rng(7)
    times = np.cumsum(rng.uniform(0.08, 0.4, 40)) + 0.05
    speeds = rng.uniform(1.0, 10.0, len(times))
    x = render_onsets(times, speeds, times[-1] + 0.5)
    found = detect_onsets(x, RATE)
    assert len(found) == len(times)
    assert np.max(np.abs(found - times)) < 0.002


def test_onsets_in_a_file_match_too():
    times = np.array([0.1, 0.35, 0.6, 0.61 + 0.05])
    buffer = io.BytesIO()
    write_wav(buffer, times, [3, 6, 2, 8], 1.0, subtype="PCM_24")
    buffer.seek(0)
    x, rate = sf.read(buffer, dtype="float32")
    assert rate == RATE and sf.info(io.BytesIO(buffer.getvalue())).subtype == "PCM_24"
    assert np.max(np.abs(detect_onsets(x, rate) - times)) < 0.002


def _lag_samples(a: np.ndarray, b: np.ndarray, up: int = 16) -> float:
    """Delay of b relative to a in samples, from the cross-correlation peak after upsampling."""
    a, b = resample_poly(a, up, 1), resample_poly(b, up, 1)
    corr = correlate(b, a, mode="full", method="fft")
    k = int(np.argmax(corr))
    y0, y1, y2 = corr[k - 1 : k + 2]
    return (k - (len(a) - 1) + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)) / up


@pytest.mark.parametrize("fraction", [0.25, 0.5, 0.8])
def test_sub_sample_placement(fraction):
    t0 = 0.01
    a = render_onsets([t0], [4.0], 0.2, snares=False)
    b = render_onsets([t0 + fraction / RATE], [4.0], 0.2, snares=False)
    assert _lag_samples(a, b) == pytest.approx(fraction, abs=0.05)


def test_integer_shift_is_exact():
    a = render_onsets([0.02], [5.0], 0.5)
    b = render_onsets([0.02 + 7 / RATE], [5.0], 0.5)
    start = int(np.ceil(0.02 * RATE))
    np.testing.assert_array_equal(a[start : start + 1000], b[start + 7 : start + 1007])
    assert not np.any(a[:start])


def test_louder_impacts_have_higher_peak_and_rms():
    peaks, rms = [], []
    for v in (0.5, 2.0, 6.0, 12.0):
        x = render_onsets([0.01], [v], 0.3)
        peaks.append(np.abs(x).max())
        rms.append(np.sqrt(np.mean(x**2)))
    assert np.all(np.diff(peaks) > 0) and np.all(np.diff(rms) > 0)


def test_fixed_calibration_without_normalisation():
    # Without wires the voice is the membrane alone: peak = CALIBRATION * v.
    for v in (1.0, 10.0):
        x = render_onsets([0.01], [v], 0.5, snares=False)
        assert np.abs(x).max() == pytest.approx(audio.CALIBRATION * v, rel=0.05)
    quiet_next_to_loud = render_onsets([0.01, 0.4], [1.0, 10.0], 0.8, snares=False)
    assert np.abs(quiet_next_to_loud[: int(0.3 * RATE)]).max() == pytest.approx(
        audio.CALIBRATION, rel=0.05
    )


def test_brightness_grows_with_speed():
    def centroid(v):
        x = render_onsets([0.0], [v], 0.2, snares=False)
        spectrum = np.abs(np.fft.rfft(x))
        return np.sum(np.fft.rfftfreq(len(x), 1 / RATE) * spectrum) / np.sum(spectrum)

    assert centroid(1.0) < centroid(5.0) < centroid(15.0)


def test_snares_add_high_frequency_noise():
    on = render_onsets([0.01], [6.0], 0.3, snares=True)
    off = render_onsets([0.01], [6.0], 0.3, snares=False)
    band = np.fft.rfftfreq(len(on), 1 / RATE) > 7000
    assert np.sum(np.abs(np.fft.rfft(on))[band]) > 3 * np.sum(np.abs(np.fft.rfft(off))[band])


def test_seed_determinism():
    args = ([0.1, 0.3], [4.0, 7.0], 0.6)
    np.testing.assert_array_equal(render_onsets(*args, seed=3), render_onsets(*args, seed=3))
    assert not np.array_equal(render_onsets(*args, seed=3), render_onsets(*args, seed=4))


def test_block_rendering_equals_one_shot():
    rng = np.random.default_rng(2)
    times = np.sort(rng.uniform(0, 2.0, 30))
    speeds = rng.uniform(0.5, 9, 30)
    whole = render_onsets(times, speeds, 2.5, seed=5)
    buffer = io.BytesIO()
    done = []
    report = write_wav(
        buffer,
        times,
        speeds,
        2.5,
        seed=5,
        subtype="FLOAT",
        block_samples=1003,
        progress=done.append,
    )
    assert len(done) == -(-len(whole) // 1003) and done[-1] == 1.0 and done == sorted(done)
    buffer.seek(0)
    blocks, _ = sf.read(buffer, dtype="float32")
    np.testing.assert_array_equal(blocks, whole)
    assert report.samples == len(whole) and report.clipped == 0


@pytest.mark.parametrize("subtype", ["PCM_16", "PCM_24", "FLOAT"])
def test_a_wav_written_off_the_main_thread_is_the_same_file(tmp_path, subtype):
    """A watch session renders on worker threads, where the WAV goes through a Python
    file (sparing libsndfile's fsync): byte for byte the file the main thread writes
    through libsndfile's own, header included, and no temporary is left."""
    rng = np.random.default_rng(4)
    times = np.sort(rng.uniform(0, 2.0, 20))
    speeds = rng.uniform(0.5, 9, 20)
    options = {"subtype": subtype, "block_samples": 5000}
    here, there = tmp_path / "main.wav", tmp_path / "worker.wav"
    write_wav(here, times, speeds, 2.5, **options)
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        pool.submit(write_wav, there, times, speeds, 2.5, **options).result()
    assert there.read_bytes() == here.read_bytes()
    assert sf.info(str(there)).frames == int(np.ceil(2.5 * 44100))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["main.wav", "worker.wav"]


def test_clip_guard_reports_and_clips_pcm():
    buffer = io.BytesIO()
    with pytest.warns(ClipWarning, match="exceeds full scale .*; clipped at"):
        report = write_wav(buffer, [0.01, 0.012], [80.0, 80.0], 0.3)
    assert report.clipped > 0 and report.peak > 1
    buffer.seek(0)
    x, _ = sf.read(buffer)
    assert np.abs(x).max() <= 1.0
    floats = io.BytesIO()
    with pytest.warns(ClipWarning, match="kept unclipped in the FLOAT file"):
        write_wav(floats, [0.01, 0.012], [80.0, 80.0], 0.3, subtype="FLOAT")
    floats.seek(0)
    assert np.abs(sf.read(floats)[0]).max() == pytest.approx(report.peak, rel=1e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        render_onsets([0.01], [2.0], 0.3)


def test_user_sample_replaces_the_synth():
    n = np.arange(2000)
    sample = np.exp(-n / 300) * np.sin(2 * np.pi * 440 * n / RATE) * 0.3
    start = 4410
    x = render_onsets([start / RATE], [4.0], 0.2, sample=sample)
    expected = audio.CALIBRATION * 4.0 * sample / np.abs(sample).max()
    np.testing.assert_allclose(x[start : start + 2000], expected, atol=1e-5)
    assert not np.any(x[:start])


def test_user_sample_wav_is_resampled(tmp_path):
    path = tmp_path / "hit.wav"
    n = np.arange(1200)
    sf.write(path, np.exp(-n / 200) * np.sin(2 * np.pi * 300 * n / 22050), 22050)
    x = render_onsets([0.05], [10.0], 0.2, sample=path)
    assert np.abs(x).max() == pytest.approx(audio.CALIBRATION * 10, rel=0.02)
    assert np.max(np.abs(detect_onsets(x, RATE) - 0.05)) < 0.002


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(times=[0.1], speeds=[-1.0]), "speeds"),
        (dict(times=[-0.1], speeds=[1.0]), "times"),
        (dict(times=[0.1, 0.2], speeds=[1.0]), "2 onset times but 1"),
        (dict(times=[0.1], speeds=[1.0], sample_rate=100), "8000..384000"),
        (dict(times=[0.1], speeds=[1.0], duration=0), "duration"),
        (dict(times=[0.1], speeds=[1.0], seed=-1), "seed must be an integer >= 0"),
    ],
)
def test_bad_input_is_a_parameter_error(kwargs, match):
    args = dict(duration=1.0) | kwargs
    with pytest.raises(ParameterError, match=match):
        render_onsets(args.pop("times"), args.pop("speeds"), args.pop("duration"), **args)


def test_bad_format_and_missing_sample(tmp_path):
    with pytest.raises(ParameterError, match="PCM_16, PCM_24, FLOAT"):
        write_wav(io.BytesIO(), [0.1], [1.0], 1.0, subtype="MP3")
    with pytest.raises(ParameterError, match="cannot read audio sample"):
        render_onsets([0.1], [1.0], 1.0, sample=tmp_path / "missing.wav")


def test_renderer_writes_the_stream_onsets(tmp_path):
    onsets = (Onset(0.2, 3.0, 0, "single"), Onset(0.9, 5.0, 1, "single"))
    stream = MotorStream("t", np.zeros(1000), onsets, (), Controller())
    path = tmp_path / "t.wav"
    audio.write(stream, path, {"audio_rate": 22050})
    x, rate = sf.read(path)
    assert rate == 22050 and len(x) / rate >= stream.duration
    assert np.max(np.abs(detect_onsets(x, rate) - [0.2, 0.9])) < 0.002


@pytest.mark.parametrize("score", ["bars", "tempo_ramp", "seconds"])
def test_compiled_score_onsets_are_heard_where_compiled(score):
    from drumc.compiler import compile_file

    examples = Path(__file__).resolve().parent.parent / "scores" / "examples"
    stream = compile_file(examples / f"{score}.drum")
    times = np.array([o.time for o in stream.onsets])
    x = render_onsets(times, [o.speed for o in stream.onsets], stream.duration + 1.0)
    found = detect_onsets(x, RATE)
    # Every detection is a compiled impact, to 2 ms (to the detector's 10 ms memory
    # after an impact that follows a louder one within 50 ms: the tail of the louder
    # one can hold the 6 dB rise back, as in the h2l_p bounces of `seconds`) ...
    packed = times[np.diff(times, prepend=-1.0) <= 0.05]
    for t in found:
        late = t - packed[packed <= t]
        assert np.min(np.abs(times - t)) < 0.002 or (late.size and np.min(late) < 0.010)
    # ... and every impact 50 ms clear of the one before is detected (the closely
    # packed bounces at the end of a multiple-bounce stroke merge into one rise).
    isolated = times[np.diff(times, prepend=-1.0) > 0.05]
    assert all(np.min(np.abs(found - t)) < 0.002 for t in isolated)
