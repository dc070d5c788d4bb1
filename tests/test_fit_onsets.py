"""The onset detector and the recording checks of `drumc fit`, against independent truth:
recordings from bench/recordings.py (closed-form impacts, a synthesizer that is not
drumc's) and hand-made signals."""

import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from drumc.fit import RecordingError
from drumc.fit.onsets import Onsets, detect_onsets, groups, one_stroke, read_onsets_csv
from drumc.fit.recording import Recording, flat_runs, read_recording

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
from recordings import RATE, recording  # noqa: E402


def _detect(samples):
    return detect_onsets(Recording(np.asarray(samples, dtype=float), RATE, "test"))


def test_onsets_of_a_noisy_recording_are_within_a_quarter_millisecond_of_the_impacts():
    samples, truth = recording(0.88, 60.0, 0.3, seed=3)
    onsets = _detect(samples)
    found = 0
    for t in truth.impact_times[:15]:  # the loud part: all of these must be found
        error = np.min(np.abs(onsets.times - t))
        assert error < 2.5e-4
        found += 1
    assert found == 15
    # No onset in the silence before the stroke, none that is not an impact.
    assert onsets.times[0] > truth.silence
    assert all(np.min(np.abs(truth.impact_times - t)) < 1e-3 for t in onsets.times)


def test_levels_fall_with_the_impact_speeds():
    samples, truth = recording(0.85, 0.0, 0.25, seed=4)
    onsets = _detect(samples)
    assert np.all(np.isfinite(onsets.levels))
    # Level is proportional to speed in this synthesizer: the ratio over 8 bounces is c^8.
    ratio = onsets.levels[8] / onsets.levels[0]
    assert ratio == pytest.approx(0.85**8, rel=0.35)


def test_silence_and_noise_hold_no_onsets():
    assert len(_detect(np.zeros(RATE)).times) == 0
    noise = 0.01 * np.random.default_rng(0).standard_normal(2 * RATE)
    assert len(_detect(noise).times) == 0


def test_one_stroke_refuses_no_stroke_and_several_strokes():
    with pytest.raises(RecordingError, match="no stroke detected"):
        one_stroke(Onsets(np.array([0.1, 0.3]), np.ones(2)), "x.wav")
    stroke = 0.5 + np.cumsum(0.2 * 0.8 ** np.arange(10))
    twice = np.concatenate([stroke, stroke + 3.0])
    with pytest.raises(RecordingError, match="several strokes"):
        one_stroke(Onsets(twice, np.ones(len(twice))), "x.wav")


def test_a_stray_onset_far_from_the_stroke_is_dropped():
    stroke = 1.5 + np.cumsum(0.2 * 0.8 ** np.arange(10))
    times = np.concatenate([[0.2], stroke])
    kept = one_stroke(Onsets(times, np.ones(len(times))), "x.wav")
    assert np.array_equal(kept.times, stroke)
    assert kept.dropped == (0.2,)


def test_groups_split_where_an_interval_grows_past_the_physical_bound():
    times = np.array([0.0, 0.2, 0.36, 0.49, 0.59, 2.0, 2.2, 2.36])
    assert [list(g) for g in groups(times)] == [[0, 1, 2, 3, 4], [5, 6, 7]]


def test_flat_runs_find_clipping_and_not_a_loud_sine():
    t = np.arange(4410) / RATE
    sine = 0.999 * np.sin(2 * np.pi * 187 * t)
    assert flat_runs(sine).size == 0
    assert flat_runs(np.clip(3 * sine, -1, 1)).size > 0


def test_read_recording_refuses_clipped_empty_and_unreadable_files(tmp_path):
    samples, _ = recording(0.86, 0.0, 0.25, seed=1)
    sf.write(tmp_path / "clipped.wav", np.clip(10 * samples, -1, 1), RATE, subtype="PCM_16")
    with pytest.raises(RecordingError, match="clipped"):
        read_recording(tmp_path / "clipped.wav")
    sf.write(tmp_path / "empty.wav", np.zeros(0), RATE)
    with pytest.raises(RecordingError, match="no samples"):
        read_recording(tmp_path / "empty.wav")
    (tmp_path / "text.wav").write_text("not audio")
    with pytest.raises(RecordingError, match="cannot read"):
        read_recording(tmp_path / "text.wav")
    with pytest.raises(RecordingError, match="does not exist"):
        read_recording(tmp_path / "missing.wav")


def test_onset_lists_read_with_or_without_a_header(tmp_path):
    (tmp_path / "a.csv").write_text("time_s,speed_rad_s\n0.3,2\n0.1,5\n")
    onsets = read_onsets_csv(tmp_path / "a.csv")
    assert onsets.times.tolist() == [0.1, 0.3] and onsets.levels.tolist() == [5.0, 2.0]
    (tmp_path / "b.csv").write_text("0.1\n0.2\n")
    assert read_onsets_csv(tmp_path / "b.csv").times.tolist() == [0.1, 0.2]
    (tmp_path / "c.csv").write_text("when,how\n0.1,2\n")
    with pytest.raises(RecordingError, match="no time column"):
        read_onsets_csv(tmp_path / "c.csv")
    (tmp_path / "d.csv").write_text("time_s\n0.1\nsoon\n")
    with pytest.raises(RecordingError, match=r"d.csv:3: not a number"):
        read_onsets_csv(tmp_path / "d.csv")
