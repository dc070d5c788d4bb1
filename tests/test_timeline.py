"""The sorted-score listing of `drumc build --timeline`."""

from drumc.frontend import program_from_text
from drumc.timeline import format_timeline

SCORE = """\
origin 2s
tempo 120
meter 4/4
i 0.5s single
i 1:3  single
"""


def test_free_time_before_bar_1_shows_no_bar_and_metric_notes_show_their_beat():
    rows = format_timeline(program_from_text(SCORE, "t.drum")).splitlines()
    header, free, metric = rows
    assert header.split()[:4] == ["#", "line", "event", "bar:beat"]
    assert free.split()[:6] == ["0", "4", "single", "free", "-", "0.5000"]
    # Bar 1 is at 2 s; beat 3 at 120 bpm is 2 beats = 1 s later.
    assert metric.split()[:6] == ["1", "5", "single", "1:3", "2.000", "3.0000"]


def test_with_onsets_each_note_shows_its_first_hit():
    from drumc.compiler import compile_program_full

    program = program_from_text(SCORE, "t.drum")
    stream = compile_program_full(program).stream
    rows = format_timeline(program, stream.onsets).splitlines()
    firsts = [min(o.time for o in stream.onsets if o.note == i) for i in (0, 1)]
    assert rows[0].split()[9:11] == ["1st", "hit"]
    for row, first in zip(rows[1:], firsts, strict=True):
        assert float(row.split()[7]) == round(first, 4)
        assert float(row.split()[7]) > float(row.split()[5])  # the hit follows the stroke's start
