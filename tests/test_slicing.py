"""``--from`` / ``--to``: a passage of a known score against hand-computed sample indices."""

import numpy as np
import pytest
from cli_run import drumc

from drumc.compiler import compile_file_full
from drumc.errors import ParameterError
from drumc.slicing import LEAD_IN_S, compile_slice, parse_position

# 120 bpm in 4/4: a bar is 2 s, bar n starts at 2(n - 1) s; each stroke begins at its
# position (anchor start), so the note markers sit on the bars and beats.
SCORE = """\
tempo 120
meter 4/4
anchor start
i 1:1 single
i 2:1 single
i 2:3 single
i 3:1 single
i 4:1 single
"""


@pytest.fixture(scope="module")
def score(tmp_path_factory):
    path = tmp_path_factory.mktemp("slice") / "known.drum"
    path.write_text(SCORE)
    return path


def _note_starts(stream):
    return [(round(m.time * stream.rate), m.note) for m in stream.markers if m.kind == "note"]


def test_positions_parse_through_the_validation_layer():
    assert parse_position("5:1").bar == 5 and parse_position("5:2.5").beat == 2.5
    assert parse_position("12.5s").seconds == 12.5 and parse_position("3").seconds == 3.0
    for bad in ("0:1", "5:0", "x", "-1s", "1e9s", "5:"):
        with pytest.raises(ParameterError):
            parse_position(bad)


def test_bar_slice_starts_the_passage_after_the_lead_in(score):
    full = compile_file_full(score).stream
    part = compile_slice(score, parse_position("2:1"), parse_position("4:1")).stream
    lead = round(LEAD_IN_S * 1000)
    assert lead == 250
    # Bar 2 is at 2 s = sample 2000 of the score; the notes of bars 2 and 3 (2 s, 3 s, 4 s)
    # land at 250, 1250 and 2250 of the slice; bar 4's note (6 s) is past --to.
    assert _note_starts(full) == [(0, 0), (2000, 1), (3000, 2), (4000, 3), (6000, 4)]
    assert _note_starts(part) == [(250, 1), (1250, 2), (2250, 3)]
    # The notes play the score's own samples ...
    length = 1000
    np.testing.assert_array_equal(
        part.angles[250 : 250 + length], full.angles[2000 : 2000 + length]
    )
    np.testing.assert_array_equal(
        part.angles[2250:], full.angles[4000 : 4000 + len(part.angles) - 2250]
    )
    # ... the stick starts at rest at home and is prepared to the first note in the lead-in,
    assert part.angles[0] == 0.0 and part.angles[1] == 0.0
    assert abs(part.angles[249] - full.angles[2000]) < 0.05
    # and the stream ends where its last note does.
    assert len(part.angles) == 2250 + (len(full.angles) - 6000)
    onsets = [o.time for o in part.onsets]
    assert onsets == pytest.approx([o.time - 2.0 + 0.25 for o in full.onsets if 2 <= o.time < 6])


def test_seconds_slice_is_the_same_passage(score):
    bars = compile_slice(score, parse_position("2:1"), parse_position("4:1")).stream
    seconds = compile_slice(score, parse_position("2s"), parse_position("6s")).stream
    np.testing.assert_array_equal(bars.angles, seconds.angles)


def test_to_alone_keeps_the_start_and_plays_the_last_note_whole(score):
    full = compile_file_full(score).stream
    part = compile_slice(score, None, parse_position("3:1")).stream
    assert _note_starts(part) == [(0, 0), (2000, 1), (3000, 2)]
    np.testing.assert_array_equal(part.angles, full.angles[: len(part.angles)])
    assert len(part.angles) > 3000  # the note at 2:3 is not cut at 3:1


def test_empty_or_reversed_windows_are_errors(score):
    with pytest.raises(ParameterError, match="before --to"):
        compile_slice(score, parse_position("3:1"), parse_position("2:1"))
    with pytest.raises(ParameterError, match="nothing to play"):
        compile_slice(score, parse_position("4:2"), parse_position("4:3"))
    with pytest.raises(ParameterError, match="beat must be"):
        compile_slice(score, parse_position("2:7"), None)


def test_build_from_to_writes_the_slice(score, tmp_path):
    run = drumc("build", score, "--from", "2:1", "--to", "4:1", "--only", "angles", "-o", tmp_path)
    assert run.returncode == 0, run.stderr
    written = np.loadtxt(tmp_path / "known.angles.txt")
    part = compile_slice(score, parse_position("2:1"), parse_position("4:1")).stream
    np.testing.assert_allclose(written, part.angles, atol=1e-9)
    bad = drumc("build", score, "--from", "9:9", "-o", tmp_path / "x")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()
