"""``--from`` / ``--to`` on a kit score: every arm sliced at the same times, against the
whole build's per-arm streams and hand-computed sample indices."""

import csv

import mido
import numpy as np
import pytest
from cli_run import drumc
from kit_scores import groove

from drumc.compiler import compile_score
from drumc.errors import ParameterError
from drumc.slicing import compile_slice, parse_position

# 120 bpm in 4/4: bar n starts at 2(n - 1) s; anchor start: each stroke begins at its
# position, so a note's marker is its position.  Notes 0..7 in source order.
SCORE = groove(more="i 3:3 single R\ni 4:1 single K\n")
# Where each note begins in the score, s, and the arm that plays it.
STARTS = {0: 0.0, 1: 1.0, 2: 2.0, 3: 2.5, 4: 3.0, 5: 4.0, 6: 5.0, 7: 6.0}
ARMS = {0: "R", 1: "K", 2: "R", 3: "L", 4: "K", 5: "L", 6: "R", 7: "K"}
LEAD = 250  # samples before --from: the 0.25 s lead-in at 1 kHz (every arm's range is short)


@pytest.fixture(scope="module")
def score(tmp_path_factory):
    path = tmp_path_factory.mktemp("kitslice") / "groove.drum"
    path.write_text(SCORE)
    return path


@pytest.fixture(scope="module")
def full(score):
    return compile_score(score)


@pytest.fixture(scope="module")
def part(score):
    return compile_slice(score, parse_position("2:1"), parse_position("4:1"))


def _note_starts(stream):
    return {m.note: round(m.time * stream.rate) for m in stream.markers if m.kind == "note"}


def test_every_arm_starts_its_notes_at_the_same_clock(part):
    # 2:1 is 2 s in the score: sample LEAD of the slice, for every arm alike.
    expected = {n: LEAD + round((t - 2.0) * 1000) for n, t in STARTS.items() if 2.0 <= t < 6.0}
    got = {}
    for arm, c in part.arms.items():
        starts = _note_starts(c.stream)
        assert {ARMS[n] for n in starts} <= {arm}
        got.update(starts)
    assert got == expected
    # One clock: every arm's stream as long as the others, each starting at rest at home.
    assert len({len(c.stream.angles) for c in part.arms.values()}) == 1
    for c in part.arms.values():
        assert c.stream.angles[0] == c.program.rest_angle == 0.0


def test_each_arm_plays_the_whole_builds_samples(full, part):
    for arm, c in part.arms.items():
        f, p = full.arms[arm].stream, c.stream
        mine = _note_starts(p)
        whole = _note_starts(f)
        a, b = min(mine.values()), max(mine.values())
        offset = whole[min(mine, key=mine.get)] - a
        assert offset == 2000 - LEAD
        # From its first note of the passage to the beginning of its last: sample for sample.
        np.testing.assert_array_equal(p.angles[a:b], f.angles[a + offset : b + offset])
        # Its last note plays whole: its stroke up to where the arm comes back to rest.
        tail = len(p.angles) - b
        assert tail > 300


def test_kit_onsets_are_the_window_of_the_whole_build(full, part):
    shift = (2000 - LEAD) / 1000
    inside = [o for o in full.stream.onsets if 2.0 <= STARTS[o.note] < 6.0]
    assert [o.note for o in part.stream.onsets] == [o.note for o in inside]
    assert [(o.arm, o.drum) for o in part.stream.onsets] == [(o.arm, o.drum) for o in inside]
    np.testing.assert_allclose(
        [o.time for o in part.stream.onsets], [o.time - shift for o in inside], atol=1e-9
    )
    np.testing.assert_allclose(
        [o.speed for o in part.stream.onsets], [o.speed for o in inside], atol=1e-12
    )
    assert {0, 1, 7}.isdisjoint(o.note for o in part.stream.onsets)


def test_every_arm_passes_its_own_safety_verdict(part):
    assert set(part.verdicts) == {"R", "L", "K"}
    for verdict in part.verdicts.values():
        assert verdict.ok


def test_to_alone_keeps_the_kits_start(score, full):
    part = compile_slice(score, None, parse_position("2:3"))
    for arm, c in part.arms.items():
        np.testing.assert_array_equal(
            c.stream.angles, full.arms[arm].stream.angles[: len(c.stream.angles)]
        )
    assert sorted(o.note for o in part.stream.onsets) == [0, 1, 2, 3]


def test_an_arm_without_notes_in_the_passage_holds_home(score):
    part = compile_slice(score, parse_position("3:2"), parse_position("3:4"))
    assert [o.note for o in part.stream.onsets] == [6]
    for arm in ("L", "K"):
        angles = part.arms[arm].stream.angles
        assert len(angles) == len(part.arms["R"].stream.angles)
        assert not angles.any()


def test_empty_kit_window_is_an_error(score):
    with pytest.raises(ParameterError, match="nothing to play"):
        compile_slice(score, parse_position("4:2"), parse_position("4:3"))


def test_build_from_to_writes_every_arms_slice(score, part, tmp_path):
    run = drumc(
        "build",
        score,
        "--from",
        "2:1",
        "--to",
        "4:1",
        "--only",
        "angles,onsets,midi",
        "-o",
        tmp_path,
    )
    assert run.returncode == 0, run.stderr
    for arm in ("R", "L", "K"):
        assert f"arm {arm}: ok" in run.stdout
        written = np.loadtxt(tmp_path / f"groove.{arm}.angles.txt")
        np.testing.assert_allclose(written, part.arms[arm].stream.angles, atol=1e-9)
    with open(tmp_path / "groove.onsets.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [(int(r["note"]), r["arm"]) for r in rows] == [
        (2, "R"),
        (3, "L"),
        (4, "K"),
        (5, "L"),
        (6, "R"),
    ]
    notes = [
        m.note for m in mido.MidiFile(tmp_path / "groove.mid") if m.type == "note_on" and m.velocity
    ]
    # hihat 42, snare 38, kick 36, tom_hi 48, snare 38: the window's hits on their GM notes only.
    assert notes == [42, 38, 36, 48, 38]
    bad = drumc("build", score, "--from", "4:2", "--to", "4:3", "-o", tmp_path / "x")
    assert bad.returncode == 2 and "nothing to play" in bad.stderr
    assert not (tmp_path / "x").exists()
