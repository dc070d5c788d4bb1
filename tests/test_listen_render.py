"""drumc's side of a pair: impacts from a library stroke, a score note or an onsets CSV."""

from __future__ import annotations

import numpy as np
import pytest

from drumc import frontend, library
from drumc.errors import DrumcError
from drumc.listen.plan import Source
from drumc.listen.render import impacts, render_source


def test_score_note_plays_the_library_stroke(tmp_path):
    score = tmp_path / "s.drum"
    score.write_text('orchestra "rdp"\ni 0s single\ni 1s gravity_mf\n')
    times, speeds = impacts(Source("score", score, note=1))
    ref = library.simulate(frontend.rdp_strokes()["gravity_mf"])
    # Note 1 starts at 1 s; relative to its start it is the bare library stroke.
    assert np.allclose(times, ref.impact_times, atol=1e-9)
    assert np.allclose(speeds, ref.impact_speeds, rtol=1e-9)


def test_missing_score_note(tmp_path):
    score = tmp_path / "s.drum"
    score.write_text('orchestra "rdp"\ni 0s single\n')
    with pytest.raises(DrumcError, match="has no note 4"):
        impacts(Source("score", score, note=4))


def test_onsets_csv_errors_name_the_line(tmp_path):
    hits = tmp_path / "hits.csv"
    hits.write_text("time_s,speed_rad_s\n0.1,2\n0.2,-1\n")
    with pytest.raises(DrumcError) as info:
        impacts(Source("onsets", hits))
    assert info.value.format().startswith(f"{hits}:3:1: error:")


def test_rendered_length_defaults_to_last_impact_plus_tail(tmp_path):
    hits = tmp_path / "hits.csv"
    hits.write_text("time_s,speed_rad_s\n0.1,2\n0.6,1\n")
    audio = render_source(Source("onsets", hits, delay=0.2), 8000, None)
    assert len(audio) == int(np.ceil((0.6 + 0.2 + 1.0) * 8000))
    assert render_source(Source("onsets", hits, duration=0.5), 8000, 2.0).shape == (4000,)


def test_unknown_library_stroke_suggests_the_closest_names():
    with pytest.raises(DrumcError, match="unknown stroke 'gravity_fff'") as info:
        impacts(Source("stroke", name="gravity_fff"))
    assert "did you mean 'gravity_f' or 'gravity_mf'" in info.value.format()
