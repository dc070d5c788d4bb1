"""`drumc preview` on a kit score: every arm on its own loop, its notes struck on the heads
of their own drums (thesis Eq. 16 under that arm), reported and written per arm."""

import csv
import json
import math

import numpy as np
import pytest
from cli_run import drumc
from kit_scores import three_heights

from drumc.compiler import compile_score
from drumc.preview import default_plant, preview

# The right hand on three drums at three heights, the left on the snare, the pedal on the kick.
SCORE = three_heights()
STICK_PIVOT = 0.27  # m, the Mini-ball hand stick of kit.orc (pivot to tip)
# Height under R of each of its drums here (kit.orc), m: the head at −asin(h/x).
R_HEIGHTS = {"hihat": 0.06, "tom_floor": 0.09, "crash": 0.04}


@pytest.fixture(scope="module")
def score(tmp_path_factory):
    path = tmp_path_factory.mktemp("kitpreview") / "hands.drum"
    path.write_text(SCORE)
    return path


@pytest.fixture(scope="module")
def kit(score):
    return compile_score(score)


def test_each_arm_strikes_the_head_of_each_notes_drum(kit):
    arm = kit.arms["R"]
    result = preview(arm, default_plant())
    assert [n.note for n in result.notes] == [0, 2, 4]
    assert all(n.hit for n in result.notes)
    drums = {o.note: o.drum for o in arm.stream.onsets}
    trace = result.trace
    for n in result.notes:
        # Where the tracked stick turned at its strike: the head of that note's own drum.
        head = -math.asin(R_HEIGHTS[drums[n.note]] / STICK_PIVOT)
        tick = round(n.tracked_s * trace.rate)
        lowest = float(trace.angle[max(tick - 3, 0) : tick + 4].min())
        assert lowest == pytest.approx(head, abs=3e-3)
    # The hi-hat (6 cm) is higher than the floor tom (9 cm): the strikes are at different angles.
    assert -math.asin(0.06 / STICK_PIVOT) - -math.asin(0.09 / STICK_PIVOT) > 0.1


def test_preview_cli_reports_and_writes_per_arm(score, kit, tmp_path):
    run = drumc("preview", score, "--json", "-o", tmp_path)
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout)
    assert list(report["arms"]) == ["R", "L", "K"]
    for name, arm in kit.arms.items():
        mine = report["arms"][name]
        assert [n["note"] for n in mine["notes"]] == sorted({o.note for o in arm.stream.onsets})
        assert mine["summary"]["misses"] == 0
        with open(tmp_path / f"hands.{name}.tracked.csv", newline="") as handle:
            rows = list(csv.DictReader(handle))
        assert len(rows) == len(arm.stream.angles)
        written = np.array([float(r["written_rad"]) for r in rows])
        np.testing.assert_allclose(written, arm.stream.angles, atol=1e-9)
    assert not (tmp_path / "hands.tracked.csv").exists()
    text = drumc("preview", score)
    assert text.returncode == 0, text.stderr
    for name in ("R", "L", "K"):
        assert f"preview hands arm {name}: plant rdp" in text.stdout


def test_preview_strict_names_the_arm_that_misses(score, tmp_path):
    # A motor far too weak for the pedal and the hands: notes are missed, the arm named.
    weak = drumc("preview", score, "--strict", "--torque-limit", "0.01")
    assert weak.returncode == 2
    assert "drumc: preview --strict: arm " in weak.stderr and "missed" in weak.stderr
