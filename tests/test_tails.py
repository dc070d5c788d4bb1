"""Tails give way: the issue's scores that used to collide now build, hit on the
beat, stay smooth at every cut and pass the independent re-check."""

import warnings

import numpy as np
import pytest
from cli_run import drumc
from recheck import limits_from_manifest, problems, read

from drumc.compiler import compile_program_full
from drumc.errors import DrumcError, SourceWarning
from drumc.frontend import program_from_text
from drumc.tails import State, move

SIXTEENTHS = "origin 0.5s\ntempo 100\nrepeat 32 1:1 every=1/4b {\n  i 0 single\n}\n"
ROLL_THEN_EIGHTH = "origin 0.5s\ntempo 100\ni 1:1 gravity_f\ni 1:1.5 single\ni 1:2 single\n"


def _compile(text):
    return compile_program_full(program_from_text(text, "t.drum"))


def _first_hits(stream):
    firsts = {}
    for onset in sorted(stream.onsets, key=lambda o: o.time):
        firsts.setdefault(onset.note, onset.time)
    return firsts


def test_the_quintic_matches_both_ends_by_hand():
    a, b = State(0.1, -2.0, 30.0), State(0.4, 0.5, 0.0)
    path = move(a, b, 200, 1000)
    t = np.arange(1, 200) / 1000
    coeffs = np.polyfit(t, path, 5)[::-1]  # exact: the samples lie on one quintic
    T = 0.2
    value = sum(c * T**k for k, c in enumerate(coeffs))
    slope = sum(k * c * T ** (k - 1) for k, c in enumerate(coeffs) if k)
    assert coeffs[0] == pytest.approx(0.1, abs=1e-9)
    assert coeffs[1] == pytest.approx(-2.0, abs=1e-6)
    assert 2 * coeffs[2] == pytest.approx(30.0, abs=1e-3)
    assert value == pytest.approx(0.4, abs=1e-9) and slope == pytest.approx(0.5, abs=1e-5)


def test_a_sixteenth_grid_at_100_bpm_of_single_builds_on_the_beat():
    comp = _compile(SIXTEENTHS)
    firsts = _first_hits(comp.stream)
    assert len(firsts) == 32
    for k in range(32):  # 0.5 s + k sixteenths of 0.6 s
        assert abs(firsts[k] - (0.5 + k * 0.15)) <= 0.5e-3
    assert comp.verdict.ok


def test_a_multi_bounce_stroke_followed_by_an_eighth_is_cut():
    comp = _compile(ROLL_THEN_EIGHTH)
    (roll,) = [s for s in comp.assembly.segments if s.kind == "note" and s.note == 0]
    assert roll.stop - roll.start < 1000  # 5 s of bounces cut to less than 1 s
    firsts = _first_hits(comp.stream)
    assert abs(firsts[1] - 0.8) <= 0.5e-3 and abs(firsts[2] - 1.1) <= 0.5e-3


def test_angle_and_velocity_are_continuous_at_every_cut():
    comp = _compile(ROLL_THEN_EIGHTH + "i 1:2.5 single\n")
    theta, rate = comp.stream.angles, comp.stream.rate
    c = comp.program.controller
    for seg in comp.assembly.segments:
        if seg.kind != "prep":
            continue
        k = seg.start  # first move sample; k - 1 is the last sample of the cut stroke
        before = (theta[k - 1] - theta[k - 2]) * rate
        after = (theta[k] - theta[k - 1]) * rate
        assert abs(after - before) <= c.max_accel / rate  # velocity: no jump beyond one tick
        assert abs(theta[k] - theta[k - 1]) * rate <= c.max_speed


def test_cut_streams_pass_the_independent_recheck(tmp_path):
    score = tmp_path / "cut.drum"
    score.write_text(SIXTEENTHS + "i 6:1 gravity_f\ni 6:1.5 single\ni 6:2 single\n")
    result = drumc(
        "build", str(score), "-o", str(tmp_path / "out"), "--only", "angles,onsets,manifest"
    )
    assert result.returncode == 0, result.stderr
    folder = tmp_path / "out"
    angles, onsets = read(folder, "cut")
    assert problems(angles, onsets, limits_from_manifest(folder, "cut")) == []


def test_ring_keeps_the_tail_and_the_error_is_musical():
    with pytest.raises(DrumcError) as info:
        _compile("origin 0.5s\ntempo 100\ni 1:1 gravity_f ring\ni 1:2 single\n")
    error = getattr(info.value, "errors", [info.value])[0]
    assert error.span.line == 4
    assert "'single' at 1:2 needs" in error.message and "which rings until" in error.message
    assert " ms short" in error.message and "drop its ring" in error.hint
    # The score-wide statement does the same, and `tails cut` undoes it.
    with pytest.raises(DrumcError):
        _compile("tails ring\norigin 0.5s\ntempo 100\ni 1:1 gravity_f\ni 1:2 single\n")
    _compile("tails ring\ntails cut\norigin 0.5s\ntempo 100\ni 1:1 gravity_f\ni 1:2 single\n")


def test_a_note_too_soon_after_a_hit_names_bar_beat_and_shortfall():
    with pytest.raises(DrumcError) as info:
        _compile("origin 0.5s\ntempo 100\ni 1:1 gravity_f\ni 1:1.25 gravity_f\n")
    error = getattr(info.value, "errors", [info.value])[0]
    assert error.message.startswith("'gravity_f' at 1:1.25 needs ")
    assert "'gravity_f' at 1:1 (line 3), which must hit first" in error.message
    assert error.hint.startswith("place it at 1:")


def test_a_bare_number_in_a_metric_score_warns_and_means_seconds():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        comp = _compile("origin 0.5s\ntempo 60\ni 1:1 single dur=1\ni 2 single\n")
    texts = [str(w.message) for w in caught if issubclass(w.category, SourceWarning)]
    assert len(texts) == 2
    assert texts[0].startswith("t.drum:3:18: a bare number is seconds")
    assert "write 1s to keep seconds, or 1b for beats" in texts[0]
    assert texts[1].startswith("t.drum:4:3:")
    assert comp.program.notes[1].start == pytest.approx(2.0)  # seconds, as warned
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _compile("i 1 single\ni 2 single\n")  # free time: bare seconds are fine
    assert not [w for w in caught if issubclass(w.category, SourceWarning)]
