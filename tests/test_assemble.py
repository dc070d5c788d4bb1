import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic import FLOOR, bounce, ramp

from drumc.assemble import PREP_PREFERRED_S, assemble
from drumc.controller import Controller
from drumc.errors import ErrorList, SourceError, Span
from drumc.physics.restore import MIN_JERK_PEAK_ACCEL, MIN_JERK_PEAK_SPEED
from drumc.physics.spec import BounceStroke, SigmoidStroke
from drumc.program import PlacedNote, PlacedRest, Program
from drumc.realize import realize
from drumc.tails import State, move

HIT = BounceStroke(theta0=0.3, length_samples=1000)
DEFAULT = Controller()
LIFT = SigmoidStroke(start=0.0, end=0.4, length_samples=300)
FLAT = SigmoidStroke(start=0.3, end=0.3, length_samples=1000)
RESULTS = {HIT: bounce(n=1000), LIFT: ramp(0.0, 0.4, n=300), FLAT: ramp(0.3, 0.3, n=1000)}


def simulate(spec):
    return RESULTS[spec]


def note(i, start, spec=HIT, line=None, **kw):
    span = Span("t.drum", line, 1) if line else None
    name = {HIT: "hit", LIFT: "lift", FLAT: "flat"}[spec]
    return PlacedNote(i, start, name, spec, span=span, **kw)


def compile_(notes, rests=(), controller=DEFAULT, rest_angle=0.3):
    program = Program("t", "t.drum", tuple(notes), tuple(rests), controller, None, rest_angle)
    return assemble(realize(program, simulate), program)


def test_min_jerk_constants_match_the_curve():
    u = np.linspace(0, 1, 200001)
    ds = 30 * u**2 - 60 * u**3 + 30 * u**4
    dds = 60 * u - 180 * u**2 + 120 * u**3
    assert ds.max() == pytest.approx(MIN_JERK_PEAK_SPEED, rel=1e-6)
    assert np.abs(dds).max() == pytest.approx(MIN_JERK_PEAK_ACCEL, rel=1e-6)


def test_a_move_from_rest_to_rest_is_the_minimum_jerk_curve():
    # Both ends at rest: the quintic is 10u³ − 15u⁴ + 6u⁵, sampled strictly inside.
    path = move(State(0.0, 0.0, 0.0), State(1.0, 0.0, 0.0), 100, 1000)
    u = np.arange(1, 100) / 100
    np.testing.assert_allclose(path, 10 * u**3 - 15 * u**4 + 6 * u**5, atol=1e-12)


def test_notes_land_on_rounded_samples_with_subsample_onsets():
    a = compile_([note(0, 0.0), note(1, 1.2004)])
    s = a.stream
    assert len(s.angles) == 1000 + 200 + 1000
    hit = RESULTS[HIT]
    np.testing.assert_array_equal(s.angles[1200:2200], hit.angles)
    second = [o.time for o in s.onsets if o.note == 1]
    np.testing.assert_allclose(second, 1.2 + hit.impact_times)
    assert [m.kind for m in s.markers] == ["note", "prep", "note"]


def test_preparation_inserted_at_end_of_gap_with_preferred_length():
    # hit ends at the floor, the next hit starts at 0.3 rad: a preparation is needed.
    a = compile_([note(0, 0.0), note(1, 2.0)])
    preps = [seg for seg in a.segments if seg.kind == "prep"]
    assert len(preps) == 1
    prep = preps[0]
    assert prep.stop == 2000 and prep.stop - prep.start == round(PREP_PREFERRED_S * 1000)
    np.testing.assert_array_equal(a.stream.angles[1000 : prep.start], FLOOR)
    # The move's last sample is one tick before the note's first, at 0.3 rad.
    assert a.stream.angles[prep.stop - 1] == pytest.approx(0.3, abs=1e-4)


def test_short_gap_uses_whole_gap_when_feasible():
    a = compile_([note(0, 0.0), note(1, 1.1)])
    (prep,) = [seg for seg in a.segments if seg.kind == "prep"]
    assert (prep.start, prep.stop) == (1000, 1100)


def test_too_short_gap_is_an_error_at_the_later_note_naming_the_shortfall():
    slow = Controller(max_speed=2.0, max_accel=50.0)  # 0.56 rad needs > 0.5 s
    with pytest.raises(SourceError) as info:
        compile_([note(0, 0.0, line=3), note(1, 0.3, line=4)], controller=slow)
    assert info.value.span.line == 4
    message = info.value.message
    # 1.875 · 0.56 rad / (0.98 · 2 rad/s) = 0.536 s from the head after the hit.
    need = int(re.search(r"needs (\d+) ms to rise from the head", message)[1])
    assert 530 <= need <= 560
    assert "'hit' at 0.000 s (line 3), which must hit first" in message
    free = int(re.search(r"leaves (\d+) ms", message)[1])
    short = int(re.search(r"(\d+) ms short", message)[1])
    assert short >= need - free  # free is clipped at 0 in the message
    assert info.value.hint.startswith("place it at ")


def test_a_note_inside_a_ringing_tail_cuts_it_and_the_stream_stays_smooth():
    a = compile_([note(0, 0.0, line=3), note(1, 0.5, line=4)])
    segs = [(seg.kind, seg.note, seg.start, seg.stop) for seg in a.segments]
    first = [seg for seg in segs if seg[0] == "note" and seg[1] == 0][0]
    prep = [seg for seg in segs if seg[0] == "prep" and seg[1] == 1][0]
    assert first[3] == prep[2] and prep[3] == 500  # the tail gives way to the move
    theta = a.stream.angles
    speed = np.abs(np.diff(theta)) * 1000
    accel = np.abs(np.diff(theta, 2)) * 1e6
    cut_at = prep[2]
    assert speed[cut_at - 3 : 500].max() <= DEFAULT.max_speed
    assert accel[cut_at - 3 : 499].max() <= DEFAULT.max_accel
    # The impacts after the cut are gone from the onsets; those before stay.
    kept = [o.time for o in a.stream.onsets if o.note == 0]
    assert kept and max(kept) < cut_at / 1000
    assert min(o.time for o in a.stream.onsets if o.note == 1) >= 0.5


def test_a_note_before_the_previous_hit_is_an_error_not_a_cut():
    with pytest.raises(SourceError) as info:
        compile_([note(0, 0.0, line=3), note(1, 0.1, line=4)])
    assert info.value.span.line == 4 and "which must hit first" in info.value.message


def test_a_ringing_note_is_not_cut():
    ringing = PlacedNote(0, 0.0, "hit", HIT, span=Span("t.drum", 3, 1), ring=True)
    with pytest.raises(SourceError) as info:
        compile_([ringing, note(1, 0.5, line=4)])
    assert "which rings until 1.000 s" in info.value.message
    assert "drop its ring" in info.value.hint


def test_rounding_overlap_of_one_sample_trims_the_earlier_phrase():
    # Starts round to samples 1 and 1000, but the first phrase would end at 1001.
    a = compile_([note(0, 0.0006, spec=FLAT), note(1, 1.0004, spec=FLAT)], rest_angle=0.3)
    assert len(a.stream.angles) == 1000 + 1000
    first = [seg for seg in a.segments if seg.note == 0 and seg.kind == "note"][0]
    assert (first.start, first.stop) == (1, 1000)


def test_rest_holds_its_angle_and_carries_the_preparations():
    rest = PlacedRest(1.0, 1.0, 0.1)
    a = compile_([note(0, 0.0), note(1, 2.0)], rests=[rest])
    s = a.stream.angles
    kinds = [(seg.kind, seg.start, seg.stop) for seg in a.segments]
    assert kinds[1] == ("prep", 1000, 1250)  # into the rest, at its start
    assert kinds[-2] == ("prep", 1750, 2000)  # out of it, at the end of the gap
    np.testing.assert_array_equal(s[1250:1750], 0.1)
    assert [m.kind for m in a.stream.markers] == ["note", "prep", "rest", "prep", "note"]


def test_first_note_is_prepared_from_the_rest_angle():
    a = compile_([note(0, 0.5, spec=LIFT)], rest_angle=0.3)
    assert a.stream.angles[0] == 0.3
    (prep,) = [seg for seg in a.segments if seg.kind == "prep"]
    assert prep.stop == 500


def test_first_note_at_zero_far_from_rest_angle_is_an_error():
    with pytest.raises(SourceError, match="'lift' at 0.000 s needs .* the start of the stream"):
        compile_([note(0, 0.0, spec=LIFT, line=2)], rest_angle=0.3)


def test_head_floor_taken_from_striking_strokes():
    a = compile_([note(0, 0.0), note(1, 1.5, spec=LIFT)])
    assert a.floor == FLOOR
    assert compile_([note(0, 0.3, spec=LIFT)], rest_angle=0.0).floor == -math.inf


def test_stream_is_deterministic_and_array_based():
    notes = [note(i, 1.5 * i) for i in range(50)]
    a, b = compile_(notes), compile_(notes)
    np.testing.assert_array_equal(a.stream.angles, b.stream.angles)
    assert len(a.stream.onsets) == 50 * len(RESULTS[HIT].impact_times)


# ---- realize


def test_realize_simulates_each_spec_once_and_transforms_each_variant_once():
    calls = []

    def counting(spec):
        calls.append(spec)
        return RESULTS[spec]

    notes = [note(i, 2.0 * i, stretch=1.5 if i % 2 else 1.0) for i in range(6)]
    program = Program("t", "t.drum", tuple(notes), (), DEFAULT, None, 0.3)
    phrases = realize(program, counting)
    assert calls == [HIT]
    assert phrases[1].result is phrases[3].result and phrases[0].result is RESULTS[HIT]
    assert phrases[1].length == 1500


def test_range_lo_near_the_head_snaps_onto_it():
    program = Program("t", "t.drum", (note(0, 0.0, range=(-0.2605, 0.5)),), (), DEFAULT, None)
    (phrase,) = realize(program, simulate)
    assert phrase.result.angles.min() == FLOOR and phrase.result.angles.max() == 0.5


def test_range_lo_off_the_head_is_an_error_per_note():
    notes = (note(0, 0.0, line=3, range=(0.0, 0.5)), note(1, 2.0, line=4, range=(-0.4, 0.5)))
    program = Program("t", "t.drum", notes, (), DEFAULT, None)
    with pytest.raises(ErrorList) as info:
        realize(program, simulate)
    first, second = info.value.errors
    assert (first.span.line, second.span.line) == (3, 4)
    assert "in the air" in first.message and "below the head" in second.message


def test_bad_stretch_is_reported_at_its_note():
    program = Program("t", "t.drum", (note(0, 0.0, line=7, stretch=5000.0),), (), DEFAULT, None)
    with pytest.raises(SourceError) as info:
        realize(program, simulate)
    assert info.value.span.line == 7 and "stretch factor must be in" in info.value.message


def test_an_empty_score_is_an_error_not_an_empty_stream():
    with pytest.raises(SourceError, match="no notes or rests"):
        compile_([])


@settings(max_examples=30, deadline=None)
@given(
    gaps=st.lists(st.floats(0.0, 0.6), min_size=1, max_size=8),
    kinds=st.lists(st.sampled_from(["hit", "lift", "flat", "rest"]), min_size=8, max_size=8),
)
def test_random_layouts_are_continuous_and_keep_every_phrase(gaps, kinds):
    specs = {"hit": HIT, "lift": LIFT, "flat": FLAT}
    notes, rests, t = [], [], 0.3
    for gap, kind in zip(gaps, kinds, strict=False):
        if kind == "rest":
            rests.append(PlacedRest(t, 0.5, 0.2))
            t += 0.5 + gap
        else:
            notes.append(note(len(notes), t, spec=specs[kind]))
            t += len(RESULTS[specs[kind]].angles) / 1000 + gap
    try:
        a = compile_(notes, rests, rest_angle=0.3)
    except (SourceError, ErrorList) as error:
        assert all(" short" in e.message for e in getattr(error, "errors", [error]))
        return
    s = a.stream
    # Every phrase is played sample for sample from its rounded start until the
    # next item cuts it, and never cut before its first impact.
    for n in notes:
        start = round(n.start * 1000)
        (seg,) = [g for g in a.segments if g.kind == "note" and g.note == n.index]
        played = RESULTS[n.spec].angles[: seg.stop - start]
        np.testing.assert_array_equal(s.angles[start : seg.stop], played)
        hits = RESULTS[n.spec].impact_times
        assert not len(hits) or seg.stop - start > hits[0] * 1000
    # Segments tile the stream; onsets are sorted; preparations respect the limits.
    assert [seg.start for seg in a.segments[1:]] == [seg.stop for seg in a.segments[:-1]]
    assert a.segments[-1].stop == len(s.angles)
    times = [o.time for o in s.onsets]
    assert times == sorted(times)
    for seg in a.segments:
        if seg.kind == "prep":
            piece = s.angles[max(seg.start - 1, 0) : seg.stop]
            assert np.abs(np.diff(piece)).max() * 1000 <= DEFAULT.max_speed
            assert np.abs(np.diff(piece, 2)).max(initial=0) * 1e6 <= DEFAULT.max_accel


def test_stream_grip_follows_the_notes_and_is_zero_elsewhere():
    gripped = bounce(n=1000)
    marked = np.linspace(1.0, 2.0, 1000)  # a recognisable grip, distinct per sample
    RESULTS[HIT] = type(gripped)(
        gripped.angles,
        gripped.impact_times,
        gripped.impact_speeds,
        marked,
        gripped.spec,
        gripped.floor,
        gripped.rate,
    )
    try:
        stream = compile_([note(0, 1.0), note(1, 3.0)]).stream
    finally:
        RESULTS[HIT] = bounce(n=1000)
    assert stream.grip.shape == stream.angles.shape
    np.testing.assert_array_equal(stream.grip[1000:2000], marked)
    np.testing.assert_array_equal(stream.grip[3000:4000], marked)
    assert not stream.grip[:1000].any() and not stream.grip[2000:3000].any()


def test_too_soon_notes_are_reported_in_one_run():
    slow = Controller(max_speed=2.0, max_accel=50.0)
    notes = [
        note(0, 0.0, line=3),
        note(1, 0.05, line=4),  # before the first note's hit
        note(2, 3.0, line=5),
        note(3, 3.3, line=6),  # 130 ms after line 5's hit: too short at these limits
    ]
    with pytest.raises(ErrorList) as info:
        compile_(notes, controller=slow)
    assert [e.span.line for e in info.value.errors] == [4, 6]
    assert all(" ms short" in e.message for e in info.value.errors)


def test_a_note_inside_a_long_note_without_impacts_cuts_it():
    long = PlacedNote(0, 0.0, "flat", FLAT, stretch=3.0, span=Span("t.drum", 3, 1))
    a = compile_([long, note(1, 0.5, line=4), note(2, 1.6, line=5)])
    assert [seg.kind for seg in a.segments if seg.note == 0] == ["note"]
    (first,) = [seg for seg in a.segments if seg.note == 0]
    assert first.stop <= 500


def test_round_off_between_phrases_needs_no_preparation():
    # A stretched phrase can end a few 1e-8 rad off its nominal angle; a note
    # starting right after it must not demand a preparation in a zero gap.
    near = SigmoidStroke(start=0.3 + 5e-8, end=0.3, length_samples=1000)
    RESULTS[near] = ramp(0.3 + 5e-8, 0.3, n=1000)
    try:
        notes = [note(0, 1.0, FLAT), PlacedNote(1, 2.0, "near", near)]
        stream = compile_(notes).stream
    finally:
        del RESULTS[near]
    assert [m.kind for m in stream.markers] == ["note", "note"]
