"""`anchor impact`: a note's position is where its first impact lands, not where it begins."""

import io
import math
import re

import mido
import pytest

from drumc.compiler import compile_program_full
from drumc.errors import DrumcError
from drumc.frontend import program_from_text
from drumc.render import midi
from drumc.timeline import format_timeline

BPM = 80
BEAT_S = 60 / BPM  # 0.75 s per quarter note
RATE = 1000

METRIC = f"""\
tempo {BPM}
meter 4/4
anchor impact
i 1:2    single
i 1:3    single
i 1:4    single stretch=1.1
i 2:1    single
i 2:2.5  single dur=1/2b
i 2:4    single
i 3:1    single
i 3:3    single reverse
"""
# Quarter-note beats from bar 1, beat 1 (= 0 s), counted by hand from the bar:beat above.
BEATS = [1, 2, 3, 4, 5.5, 7, 8, 10]


def _compile(text: str):
    return compile_program_full(program_from_text(text, "t.drum"))


def _first_hits(stream) -> dict[int, float]:
    firsts: dict[int, float] = {}
    for onset in sorted(stream.onsets, key=lambda o: o.time):
        firsts.setdefault(onset.note, onset.time)
    return firsts


def _note_begins(assembly) -> dict[int, int]:
    """Sample where each note's own samples begin (its 'note' segment)."""
    return {s.note: s.start for s in assembly.segments if s.kind == "note"}


def _errors(text: str) -> list[DrumcError]:
    with pytest.raises(DrumcError) as info:
        compile_program_full(program_from_text(text, "t.drum"))
    return getattr(info.value, "errors", [info.value])


def test_first_impacts_land_on_the_hand_computed_beats():
    comp = _compile(METRIC)
    firsts = _first_hits(comp.stream)
    assert len(firsts) == len(BEATS)
    for index, beat in enumerate(BEATS):
        assert abs(firsts[index] - beat * BEAT_S) <= 0.5e-3, (index, firsts[index], beat * BEAT_S)


def test_the_stroke_begins_one_first_impact_time_early_after_stretch_and_reverse():
    comp = _compile(METRIC)
    begins = _note_begins(comp.assembly)
    for phrase in comp.phrases:
        t1 = float(phrase.result.impact_times[0])
        expected = round((phrase.note.start - t1) * RATE)
        assert begins[phrase.note.index] == expected
    # The transforms move t1: the stretched and reversed notes lead by other amounts.
    leads = {round(float(p.result.impact_times[0]), 4) for p in comp.phrases}
    assert len(leads) >= 3


def test_in_bars_and_beats_the_default_is_the_impact_and_anchor_start_is_the_thesis():
    plain = METRIC.replace("anchor impact\n", "")
    a = _compile(plain)
    b = _compile(METRIC)
    # The default (auto) anchors metric notes at their impact, like `anchor impact`,
    # except the reversed one, which begins on its beat.
    firsts = _first_hits(a.stream)
    for index, beat in enumerate(BEATS[:-1]):
        assert abs(firsts[index] - beat * BEAT_S) <= 0.5e-3
    assert [n.anchor for n in a.program.notes] == ["impact"] * 7 + ["start"]
    assert [n.anchor for n in b.program.notes] == ["impact"] * 8
    thesis = _compile("origin 1s\n" + METRIC.replace("anchor impact", "anchor start"))
    begins = _note_begins(thesis.assembly)
    for index, beat in enumerate(BEATS):
        assert begins[index] == round((1 + beat * BEAT_S) * RATE)
        assert thesis.program.notes[index].anchor == "start"


def test_in_seconds_the_default_is_the_start():
    comp = _compile("i 0.5s single\ni +0.2s single\ni + single\n")
    assert [n.anchor for n in comp.program.notes] == ["start"] * 3
    begins = _note_begins(comp.assembly)
    assert begins[0] == 500


def test_a_note_option_overrides_the_statement_both_ways():
    text = f"""\
tempo {BPM}
i 1b single anchor=impact
anchor impact
i 3b single
i 5b single anchor=start
"""
    comp = _compile(text)
    assert [n.anchor for n in comp.program.notes] == ["impact", "impact", "start"]
    firsts, begins = _first_hits(comp.stream), _note_begins(comp.assembly)
    assert abs(firsts[0] - 1 * BEAT_S) <= 0.5e-3
    assert abs(firsts[1] - 3 * BEAT_S) <= 0.5e-3
    assert begins[2] == round(5 * BEAT_S * RATE)  # anchored at its start: begins on the beat
    assert firsts[2] > 5 * BEAT_S + 0.045


def test_carry_takes_the_anchor_option_along():
    program = program_from_text("i 1s single anchor=impact\ni + .\ni + single\n", "t.drum")
    assert [n.anchor for n in program.notes] == ["impact", "impact", "start"]


def test_motif_notes_keep_the_anchor_in_force_where_they_are_written():
    text = """\
motif early {
  i 0s single
}
anchor impact
motif late {
  i 0s single
}
anchor start
play early 1s
play late 2s
i 3s single
"""
    program = program_from_text(text, "t.drum")
    assert [n.anchor for n in program.notes] == ["start", "impact", "start"]


def test_a_stroke_that_would_begin_before_zero_is_an_error_at_its_note():
    comp = _compile("i 0s single\n")
    t1 = float(comp.phrases[0].result.impact_times[0])
    (error,) = _errors("anchor impact\ni 1s single\ni 0.05s single\n")
    assert (error.span.line, error.span.column) == (3, 1)
    match = re.search(r"its drop would start (\d+\.\d+) s before the score", error.message)
    assert match and float(match[1]) == pytest.approx(t1 - 0.05, abs=1e-4)
    assert f"{t1:.3f} s or later" in error.hint and "origin" in error.hint
    assert "t.drum:3:1: error:" in error.format()
    # At the hint's position (rounded up to 1 ms) the drop begins within the score.
    late = _compile(f"anchor impact\ni {math.ceil(t1 * 1000)}ms single\n")
    assert _note_begins(late.assembly)[0] >= 0


def test_anchoring_cuts_the_tail_of_the_note_before():
    # A single lasts 0.454 s: from 0.5 s it ends at 0.954 s. Anchored at its
    # impact, the note at 1.0 s begins about 0.114 s early, inside it: the tail gives way.
    comp = _compile("i 0.5s single\ni 1.0s single anchor=impact\n")
    first = [s for s in comp.assembly.segments if s.kind == "note" and s.note == 0][0]
    assert first.stop < 954
    assert abs(_first_hits(comp.stream)[1] - 1.0) <= 0.5e-3
    (error,) = _errors("i 0.5s single\ni 0.55s single anchor=impact\n")
    assert error.span.line == 2 and "which must hit first" in error.message


def test_unknown_anchor_values_are_source_errors_with_a_did_you_mean():
    errors = _errors("anchor impakt\ni 1s single anchor=strat\ni 2s single anchor\n")
    assert [(e.span.line, e.span.column) for e in errors] == [(1, 8), (2, 20), (3, 13)]
    assert errors[0].hint == "did you mean 'impact'?"
    assert errors[1].hint == "did you mean 'start'?"
    assert "anchor must be start, impact or auto" in errors[0].message


def test_midi_puts_each_anchored_notes_first_note_on_on_its_beat_tick():
    comp = _compile(METRIC)
    buffer = io.BytesIO()
    midi.save(comp.stream, file=buffer)
    buffer.seek(0)
    file = mido.MidiFile(file=buffer)
    ppq = file.ticks_per_beat
    on_ticks, now = [], 0
    for msg in file.tracks[1]:
        now += msg.time
        if msg.type == "note_on" and msg.velocity > 0:
            on_ticks.append(now)
    # The first note_on of each note, matched to its note by the compiled onsets.
    onsets = sorted(comp.stream.onsets, key=lambda o: o.time)
    assert len(on_ticks) == len(onsets)
    first = {}
    for tick, onset in zip(on_ticks, onsets, strict=True):
        first.setdefault(onset.note, tick)
    for index, beat in enumerate(BEATS):
        assert abs(first[index] - beat * ppq) <= 1, (index, first[index], beat * ppq)


def test_the_timeline_shows_the_nominal_position_and_the_actual_first_hit():
    comp = _compile(METRIC)
    rows = format_timeline(comp.program, comp.stream.onsets).splitlines()[1:]
    for row, beat in zip(rows, BEATS, strict=True):
        cols = row.split()
        assert float(cols[5]) == pytest.approx(beat * BEAT_S, abs=1e-4)
        assert abs(float(cols[7]) - beat * BEAT_S) <= 0.6e-3
        assert "anchor=impact" in row
