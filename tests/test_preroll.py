"""Pre-roll: a metric score written from 1:1 gets room before bar 1 for its first drops."""

import math

import pytest

from drumc.compiler import compile_program_full
from drumc.errors import DrumcError
from drumc.frontend import program_from_text
from drumc.preroll import PRE_ROLL_STEP_S


def _compile(text):
    return compile_program_full(program_from_text(text, "p.drum"))


def test_a_score_from_1_1_lands_its_hits_on_the_shifted_bars():
    c = _compile("tempo 120\ni 1:1 single\ni 1:3 single\ni 2:1 single\n")
    first = [o.time for o in c.stream.onsets if o.stroke == "single"]
    # single hits t1 ≈ 0.1144 s after its drop begins: bar 1 moves to the next 50 ms step.
    origin = c.program.tempo_map.origin
    assert origin == pytest.approx(math.ceil(0.1144 / PRE_ROLL_STEP_S) * PRE_ROLL_STEP_S)
    firsts = sorted({round(t, 3) for t in first})[:1]
    assert firsts[0] == pytest.approx(origin, abs=0.5e-3)
    # Every note's first impact still lands on its beat (0.5 s a beat at 120 bpm).
    by_note = {}
    for o in c.stream.onsets:
        by_note.setdefault(o.note, o.time)
    assert [by_note[i] for i in sorted(by_note)] == pytest.approx(
        [origin, origin + 1.0, origin + 2.0], abs=0.5e-3
    )


def test_an_origin_line_places_bar_1_where_it_says():
    with pytest.raises(DrumcError, match="before the score"):
        _compile("tempo 120\norigin 0s\ni 1:1 single\n")
    c = _compile("tempo 120\norigin 1s\ni 1:1 single\n")
    assert c.program.tempo_map.origin == 1.0


def test_free_time_is_never_moved():
    c = _compile("i 0s single\n")
    assert c.stream.markers[0].time == 0.0
