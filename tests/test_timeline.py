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
