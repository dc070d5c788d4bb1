"""Placement: positions, relative starts, tempo, motifs, repeats, rests, limits."""

import math
from pathlib import Path

import pytest

from drumc.errors import DrumcError, ErrorList
from drumc.frontend import load_program, program_from_text, rdp_strokes
from drumc.program import Program

SINGLE = 0.454  # s, the library's single hit
LONG = 5.0  # s, every other library stroke


def prog(text) -> Program:
    return program_from_text(text, "p.drum")


def starts(p):
    return [round(n.start, 9) for n in p.notes]


def error_of(text):
    with pytest.raises(DrumcError) as info:
        prog(text)
    e = info.value
    return e.errors[0] if isinstance(e, ErrorList) else e


def test_free_time_positions():
    p = prog("i 1s single\ni 1500ms single\ni 2500smp single\ni 4 single")
    assert starts(p) == [1.0, 1.5, 2.5, 4.0]
    assert [n.index for n in p.notes] == [0, 1, 2, 3]
    assert p.notes[0].spec == rdp_strokes()["single"] and p.notes[0].span.line == 1


def test_relative_starts():
    p = prog("i 1s single\ni + single\ni +0.5s single\ni ^+0.1s single stretch=2")
    assert starts(p) == pytest.approx([1.0, 1 + SINGLE, 1 + 2 * SINGLE + 0.5, 1 + 2 * SINGLE + 0.6])
    assert p.notes[3].stretch == 2.0
    assert p.notes[3].duration == pytest.approx(2 * SINGLE)


def test_bar_beat_with_tempo_and_tuplets():
    p = prog("tempo 120\nmeter 3/4\ni 1:1 single\ni 2:2+1/3 single\ni 3:3.5 single\n")
    # 120 bpm: a beat is 0.5 s; bar 2 beat 2+1/3 = beat 3 + 1 + 1/3
    assert starts(p) == pytest.approx([0.0, (4 + 1 / 3) * 0.5, (6 + 2.5) * 0.5])
    assert p.notes[1].beats == pytest.approx(4 + 1 / 3)


def test_six_eight_counts_eighths():
    p = prog("tempo 60\nmeter 6/8\ni 1:4 single\ni 2:1 single")
    assert starts(p) == pytest.approx([1.5, 3.0])


def test_dur_sets_stretch_in_seconds_and_beats_under_a_ramp():
    p = prog(
        "tempo 0b 60 -> 120 until 4b\ni 1s prep dur=2s\ni 4b gravity_p dur=2b\ni 0s single dur=1b"
    )
    tm = p.tempo_map
    by_stroke = {n.stroke: n for n in p.notes}
    assert by_stroke["prep"].stretch == pytest.approx(2.0 / LONG)
    # two beats at the held 120 bpm after the ramp
    assert by_stroke["gravity_p"].duration == pytest.approx(1.0)
    # one beat from 60 bpm into the ramp: t(1) = 4 ln(1.25) s
    assert by_stroke["single"].duration == pytest.approx(tm.seconds(1.0))
    assert tm.seconds(1.0) == pytest.approx(4 * math.log(1.25))


def test_beat_offsets_follow_the_tempo():
    p = prog("tempo 60\ntempo 4:1 120\ni 3:4 single dur=1/2b\ni +1/2b single dur=1/2b")
    # first note 11 s..11.5 s (beat 11 .. 11.5); +1/2b lands on beat 12 = 12 s
    assert starts(p) == pytest.approx([11.0, 12.0])


def test_motif_stretch_and_retrograde_by_hand():
    text = """motif m {
  i 0 single
  i 1s prep dur=0.5s
}
play m 10s
play m 20s stretch=2
play m 30s reverse
play m 40s stretch=0.5 reverse
"""
    p = prog(text)
    notes = [(round(n.start, 9), n.stroke, round(n.stretch, 9), n.reverse) for n in p.notes]
    # As written: single 0..0.454, prep 1..1.5 (length L = 1.5 s)
    assert notes[0:2] == [(10.0, "single", 1.0, False), (11.0, "prep", 0.1, False)]
    # Augmentation: offsets and durations doubled
    assert notes[2:4] == [(20.0, "single", 2.0, False), (22.0, "prep", 0.2, False)]
    # Retrograde: each event at L - (offset + duration), each note reversed
    assert notes[4:6] == [(30.0, "prep", 0.1, True), (30 + 1.5 - SINGLE, "single", 1.0, True)]
    # Diminution + retrograde: L = 0.75
    assert notes[6:8] == [(40.0, "prep", 0.05, True), (40 + 0.75 - SINGLE / 2, "single", 0.5, True)]


def test_repeat_back_to_back_and_on_a_grid():
    p = prog(
        "repeat 3 1s {\n i + single\n i +0.1s single\n}\n"
        "repeat 4 10s every=250ms {\n i 0 single dur=0.2s\n}"
    )
    pass_len = 2 * SINGLE + 0.1
    expected = [1 + k * pass_len + d for k in range(3) for d in (0, SINGLE + 0.1)]
    expected += [10, 10.25, 10.5, 10.75]
    assert starts(p) == pytest.approx(expected)


def test_repeat_carries_from_the_note_before_it():
    p = prog("i 0s single stretch=0.5\nrepeat 2 {\n i + . \n}")
    assert [n.stretch for n in p.notes] == [0.5, 0.5, 0.5]


def test_carry_takes_all_fields_or_one():
    p = prog(
        "i 1s gravity_f range=-0.2623..0.3 reverse stretch=0.5\n"
        "i 5s .\ni 9s . reverse=no\ni 13s single range=."
    )
    a, b, c, d = p.notes
    assert (b.stroke, b.range, b.reverse, b.stretch) == ("gravity_f", (-0.2623, 0.3), True, 0.5)
    assert (c.reverse, c.stretch) == (False, 0.5)
    assert (d.stroke, d.range, d.stretch) == ("single", (-0.2623, 0.3), 1.0)


def test_range_units():
    p = prog("i 1s gravity_f range=-15..30deg")
    lo, hi = p.notes[0].range
    assert (lo, hi) == pytest.approx((-0.2617993877991494, 0.5235987755982988))


def test_rests_and_home():
    p = prog("home 0.1rad\ni 1s single\nrest + 2b angle=0.3rad\nrest + 250ms\ni + single")
    r1, r2 = p.rests
    assert (r1.start, r1.duration, r1.angle) == pytest.approx((1 + SINGLE, 2.0, 0.3))
    assert (r2.start, r2.duration, r2.angle) == pytest.approx((3 + SINGLE, 0.25, 0.1))
    assert p.notes[1].start == pytest.approx(3.25 + SINGLE)
    assert p.rest_angle == 0.1


def test_origin_moves_bar_one():
    p = prog("origin 20s\ntempo 60\ni 0s single\ni 1:1 single\ni 2:1 single")
    assert starts(p) == [0.0, 20.0, 24.0]


def test_notes_sorted_by_start_with_indices():
    p = prog("i 3s single\ni 1s single\ni 2s single")
    assert starts(p) == [1.0, 2.0, 3.0]
    assert [n.span.line for n in p.notes] == [2, 3, 1]
    assert [n.index for n in p.notes] == [0, 1, 2]


def test_program_fields():
    p = prog('orchestra "rdp"\ni 1s single')
    assert p.name == "p" and p.source == "p.drum" and p.controller.name == "rdp"


def test_score_longer_than_four_hours():
    e = error_of("i 14401s single")
    assert "4 h limit" in e.message and e.span.line == 1


def test_repeat_running_past_the_limit():
    e = error_of("repeat 100000 {\n i + prep\n}")
    assert "4 h limit" in e.message


def test_bar_beat_inside_a_motif_is_an_error():
    e = error_of("motif m {\n i 1:1 single\n}\nplay m 0s")
    assert "bar:beat is absolute" in e.message and e.span.line == 2


def test_load_program_with_relative_orchestra(tmp_path):
    (tmp_path / "mine.orc").write_text(
        'include "rdp"\nstroke soft from=gravity_pp theta0=-0.25rad\n'
    )
    (tmp_path / "piece.drum").write_text('orchestra "mine"\ni 1s soft\n')
    p = load_program(tmp_path / "piece.drum")
    assert p.notes[0].spec.theta0 == -0.25 and p.name == "piece"


def test_missing_score_file_is_a_drumc_error(tmp_path):
    with pytest.raises(DrumcError, match="score file not found"):
        load_program(tmp_path / "nope.drum")


SCORES = Path(__file__).resolve().parent.parent / "scores"


def test_every_example_score_places():
    # scores/rudiments/ holds motif libraries (no notes of their own): scores include them.
    paths = sorted(p for p in SCORES.rglob("*.drum") if p.parent.name != "rudiments")
    assert len(paths) >= 10  # the examples, alive and the listening-test score
    for path in paths:
        p = load_program(path)
        assert p.notes, path


def test_alive_uses_every_library_stroke_and_transform():
    p = load_program(SCORES / "alive.drum")
    # The 19 strokes of the library; its designed ornaments have their own example
    # (scores/examples/ornaments.drum).
    ornaments = {"flam", "drag", "double", "buzz"}
    assert {n.stroke for n in p.notes} == set(rdp_strokes()) - ornaments
    assert any(n.reverse for n in p.notes) and any(n.range for n in p.notes)
    assert any(n.stretch > 1 for n in p.notes) and any(n.stretch < 1 for n in p.notes)
    assert p.rests
    end = max(n.start + n.duration for n in p.notes)
    assert 120 <= end <= 240


def test_absurd_durations_and_origin():
    assert (
        "dur must be a finite number in [-100000, 100000] s, got inf"
        in error_of("i 1s single dur=1e309s").message
    )
    assert "stretch of" in error_of("i 1s prep dur=1ms").message
    assert "origin must be in" in error_of("origin -5s\ni 1:1 single").message


def test_play_dur_fits_the_phrase():
    p = prog("motif m {\n i 0 single\n i 1s prep dur=1s\n}\nplay m 10s dur=4s")
    # the phrase lasts 2 s as written, so dur=4s is stretch 2
    assert starts(p) == [10.0, 12.0]
    assert [n.stretch for n in p.notes] == pytest.approx([2.0, 0.4])


def test_range_may_start_at_the_head():
    p = prog("i 1s gravity_f range=head..20deg")
    lo, hi = p.notes[0].range
    assert lo == pytest.approx(-math.asin(0.07 / 0.27)) and hi == pytest.approx(math.radians(20))


def test_every_placement_error_is_reported_once_in_line_order():
    text = (
        "i 1s single\n"
        "repeat 3 5s {\n  i 0 prep dur=1ms\n}\n"  # one error, not three, and no follow-on
        "i 1e308s single\n"
        "i 20000s single\n"
    )
    with pytest.raises(ErrorList) as info:
        prog(text)
    errors = info.value.errors
    assert [(e.span.line, e.span.column) for e in errors] == [(3, 3), (5, 3), (6, 1)]
    assert "stretch of" in errors[0].message
    # a huge start is refused where it is written, compactly, not as 309 digits
    assert "in [-100000, 100000] s, got 1e+308" in errors[1].message
    assert "20000 s, beyond the 4 h limit" in errors[2].message


def test_resolve_and_placement_errors_come_in_one_report():
    text = "i 1s single\ni 1e308s single\ni 3s singel\ni 4s prep dur=1ms\n"
    with pytest.raises(ErrorList) as info:
        prog(text)
    errors = info.value.errors
    assert [e.span.line for e in errors] == [2, 3, 4]
    assert "in [-100000, 100000] s, got 1e+308" in errors[0].message
    assert "unknown stroke 'singel'" in errors[1].message
    assert "stretch of" in errors[2].message


def test_a_broken_tempo_map_is_not_placed_for_more_errors():
    # tempo 2000 is refused; placing at the default 60 bpm would wrongly put 20000:1 past 4 h
    with pytest.raises(ErrorList) as info:
        prog("tempo 2000\ni 1s singel\ni 20000:1 single\n")
    assert [e.span.line for e in info.value.errors] == [1, 2]


def test_a_motif_cycle_is_reported_with_other_errors_and_never_placed():
    with pytest.raises(ErrorList) as info:
        prog("motif a {\n play a 0\n}\nplay a 1s\ni 1s singel\n")
    assert [e.span.line for e in info.value.errors] == [2, 5]
