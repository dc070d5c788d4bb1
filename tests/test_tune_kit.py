"""`drumc tune` on a kit score: every arm tuned on its own loop (its plant, its stick, the
heads of its drums), one gain file with a table per arm, and `drumc preview --gains` /
`drumc build --gains` playing each arm its own table."""

from __future__ import annotations

import csv
import json
import shutil

import numpy as np
import pytest
from cli_run import drumc
from kit_scores import three_heights

from drumc.cli import main
from drumc.compiler import compile_score
from drumc.preview import default_plant, load_gain_file, load_gains, preview
from drumc.preview import tune as tuning
from drumc.preview.loop import GainChange, arm_for, simulate
from drumc.preview.run import stick_of
from drumc.preview.schedule import format_gains, gain_schedule

# The right hand on three drums (two strokes), the left on the snare, the pedal on the kick.
SCORE = three_heights("tap")
ARMS = ["R", "L", "K"]
STROKES = {"R": {"tap", "single"}, "L": {"single"}, "K": {"single"}}
FIGURES = ("tracking_rms_rad", "max_error_rad", "misses", "first_hit_lag_rms_ms",
           "worst_lag_ms", "saturated_ms", "onsets_struck")  # fmt: skip


@pytest.fixture(scope="module")
def score(tmp_path_factory):
    path = tmp_path_factory.mktemp("kittune") / "hands.drum"
    path.write_text(SCORE)
    return path


@pytest.fixture(scope="module")
def kit(score):
    return compile_score(score)


@pytest.fixture(scope="module")
def tuned(score, tmp_path_factory):
    """(the --json report, the gain file) of one tune of every arm."""
    out = tmp_path_factory.mktemp("tuned")
    done = drumc("tune", score, "-o", out, "--evaluations", "6", "--json")
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout), out / "hands.gains.toml"


def test_tuning_windows_meet_the_heads_the_arms_preview_meets(kit):
    # Each stroke's window, run with the starting gains from its saved state, retraces the
    # whole-arm preview exactly: the search sees each note's own drum head, not the arm's
    # lowest one (without the head schedule R's hi-hat note is off by tens of mrad).
    plant = default_plant()
    start = [GainChange(0, plant.kp, plant.ki, plant.kd)]
    heads = {}
    for name, arm_compilation in kit.arms.items():
        stick, restitution = stick_of(arm_compilation)
        arm = arm_for(plant, stick, arm_compilation.stream.head, restitution)
        before = preview(arm_compilation, plant, arm=arm)
        ctx = tuning._context(arm_compilation, plant, arm, before)
        heads[name] = {h.head for h in ctx.heads or []}
        windows = tuning._windows_by_stroke(arm_compilation, ctx, before)
        assert set(windows) == STROKES[name]
        for w in (w for ws in windows.values() for w in ws):
            ref = ctx.reference[w.start : w.stop]
            moves = ctx.heads_from(w.start, w.stop)
            trace = simulate(ref, plant, arm, None, start, w.state, w.start / plant.rate, moves)
            np.testing.assert_array_equal(trace.angle, before.trace.angle[w.start : w.stop])
    assert len(heads["R"]) == 3 and len(heads["K"]) == 1  # hi-hat, floor tom, crash; kick


def test_tune_writes_a_table_per_arm(tuned, kit):
    report, path = tuned
    assert list(report["arms"]) == ARMS
    text = path.read_text()
    assert "[arm.R.default]" in text and "\n[default]" not in text
    gains = load_gain_file(path)
    assert gains.single is None and list(gains.arms) == ARMS
    own = 0
    for name in ARMS:
        figures, table = report["arms"][name], gains.arms[name]
        assert set(figures["stroke"]) == STROKES[name]
        assert set(table.strokes) <= STROKES[name]
        # The file keeps what tuning measured (to 6 decimals) and the starting gains.
        assert (table.default.kp, table.default.ki, table.default.kd) == (8.0, 40.0, 0.15)
        for key in FIGURES:
            after = table.figures["summary"]["after"][key]
            assert after == pytest.approx(figures["summary"]["after"][key], abs=1e-6)
        for stroke, g in table.strokes.items():
            assert g != table.default
            assert table.figures["stroke"][stroke]["notes"] == figures["stroke"][stroke]["notes"]
        own += len(table.strokes)
        b, a = figures["summary"]["before"], figures["summary"]["after"]
        if table.strokes:  # tuning changed this arm's run
            assert a["first_hit_lag_rms_ms"] < b["first_hit_lag_rms_ms"]
    assert own >= 2


def test_preview_plays_each_arm_its_own_table(tuned, score, kit, tmp_path):
    report, path = tuned
    done = drumc("preview", score, "--gains", path, "--json", "-o", tmp_path)
    assert done.returncode == 0, done.stderr
    shown = json.loads(done.stdout)["arms"]
    tables = load_gain_file(path).arms
    for name in ARMS:
        summary = shown[name]["summary"]
        after = report["arms"][name]["summary"]["after"]
        before = report["arms"][name]["summary"]["before"]
        # Full-precision gains read back: exactly the run tuning measured as "after".
        assert {k: summary[k] for k in FIGURES} == after
        assert summary["gains"] == str(path)
        assert summary["strokes_with_own_gains"] == len(tables[name].strokes)
        if tables[name].strokes:
            assert after != before  # so a preview ignoring the file would fail here
        # The loop ran the arm's own schedule: its strokes' gains on its notes' ticks.
        with open(tmp_path / f"hands.{name}.tracked.csv", newline="") as handle:
            rows = list(csv.DictReader(handle))
        ran = np.array([[float(r[k]) for k in ("kp", "ki", "kd")] for r in rows])
        want = gain_schedule(kit.arms[name].stream, tables[name])
        np.testing.assert_allclose(ran, want, rtol=1e-6)  # the CSV keeps 6 significant digits
    assert tables["R"].strokes, "R plays two strokes: tuning should find gains for one"


def test_a_single_table_applies_to_every_arm(tuned, score, kit, tmp_path):
    # R's table written as a one-stick file: every arm plays it (L and K its `single` gains).
    r_table = load_gain_file(tuned[1]).arms["R"]
    single = tmp_path / "one.gains.toml"
    single.write_text(format_gains(r_table, "R's table, for every arm"))
    table = load_gains(single)
    done = drumc("preview", score, "--gains", single, "--json")
    assert done.returncode == 0, done.stderr
    shown = json.loads(done.stdout)["arms"]
    plant = default_plant()
    for name, arm_compilation in kit.arms.items():
        want = preview(arm_compilation, plant, table).summary
        plain = preview(arm_compilation, plant).summary
        got = shown[name]["summary"]
        assert {k: got[k] for k in FIGURES} == {k: want[k] for k in FIGURES}
        assert got["strokes_with_own_gains"] == len(r_table.strokes)
        if "single" in r_table.strokes:
            assert got["tracking_rms_rad"] != plain["tracking_rms_rad"]


def test_tune_arm_tunes_one_arm_and_keeps_the_others(tuned, score, tmp_path):
    shutil.copy(tuned[1], tmp_path / "hands.gains.toml")
    old = load_gain_file(tmp_path / "hands.gains.toml")
    done = drumc("tune", score, "--arm", "L", "-o", tmp_path, "--evaluations", "3", "--json")
    assert done.returncode == 0, done.stderr
    assert "kept the tables of arms R, K" in done.stderr
    report = json.loads(done.stdout)
    assert list(report["arms"]) == ["L"]
    new = load_gain_file(tmp_path / "hands.gains.toml")
    assert list(new.arms) == ARMS  # the kit's order, not the order of tuning
    for name in ("R", "K"):
        assert new.arms[name].default == old.arms[name].default
        assert new.arms[name].strokes == old.arms[name].strokes
        assert new.arms[name].figures == old.arms[name].figures
    after = new.arms["L"].figures["summary"]["after"]
    for key in FIGURES:
        assert after[key] == pytest.approx(report["arms"]["L"]["summary"]["after"][key], abs=1e-6)
    # With no file to keep arms from, the file holds the one arm, and preview says what is
    # missing.
    alone = tmp_path / "alone"
    done = drumc("tune", score, "--arm", "K", "-o", alone, "--evaluations", "2")
    assert done.returncode == 0, done.stderr
    assert "tune hands arm K: plant rdp" in done.stdout and "arm K, whole score:" in done.stdout
    assert "tune hands arm R" not in done.stdout
    assert list(load_gain_file(alone / "hands.gains.toml").arms) == ["K"]
    done = drumc("preview", score, "--gains", alone / "hands.gains.toml")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert (
        f"{alone / 'hands.gains.toml'} has no gain table for arms R, L ([arm.R], [arm.L]); "
        "it holds arm K"
    ) in done.stderr


def test_tune_text_report_is_one_block_per_arm(score, tmp_path):
    done = drumc("tune", score, "-o", tmp_path, "--evaluations", "2")
    assert done.returncode == 0, done.stderr
    heads = [line for line in done.stdout.splitlines() if line.startswith("tune ")]
    assert [h.split(":")[0] for h in heads] == [f"tune hands arm {a}" for a in ARMS]
    assert "  tap " in done.stdout
    assert done.stderr.strip().endswith(f"wrote {tmp_path / 'hands.gains.toml'}")


def test_arm_flag_errors(score, tmp_path):
    one = tmp_path / "one.drum"
    one.write_text('orchestra "rdp"\nhome 0rad\ni 0.5s single\n')
    done = drumc("tune", one, "--arm", "R", "-o", tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip() == f"error: --arm R: {one} plays one stick, not a kit"
    done = drumc("tune", score, "--arm", "X", "-o", tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip() == "error: --arm X: the kit's arms are R, L, K"
    assert not list(tmp_path.glob("*.toml"))


def _edit(path, out, old: str, new: str):
    text = path.read_text()
    assert old in text
    out.write_text(text.replace(old, new))
    return out


BAD = [
    ("[arm.K.", "[arm.Q.", "[arm.Q]: the kit has no arm Q; its arms are R, L, K"),
    (
        "[arm.L.default]\nkp_nm_per_rad = 8.0",
        "[arm.L.default]\nkp_nm_per_rad = -8.0",
        "[arm.L.default] kp_nm_per_rad must be in [0, 1e+06] (N·m/rad), got -8",
    ),
    (
        "[arm.K.default]\nkp_nm_per_rad = 8.0\nki_nm_per_rad_s = 40.0\n",
        "[arm.K.default]\nkp_nm_per_rad = 8.0\n",
        "missing [arm.K.default] ki_nm_per_rad_s",
    ),
    (
        "[arm.R.default]\nkp_nm_per_rad = 8.0",
        "[arm.R.default]\nkp_nm_per_rad = 5000.0",
        "[arm.R.default]: the gains kp=5000, ki=40, kd=0.15 make the closed loop unstable",
    ),
    (
        "format = 1\n",
        "format = 1\n[default]\nkp_nm_per_rad = 8.0\nki_nm_per_rad_s = 40.0\n"
        "kd_nm_s_per_rad = 0.15\n",
        "not both: it has [default] and [arm]",
    ),
    ("[arm.R.summary.", "[arm.R.sumary.", "[arm.R] has no 'sumary'"),
]


@pytest.mark.parametrize("old, new, message", BAD)
def test_a_bad_kit_gain_file_is_an_error_naming_file_and_field(
    tuned, score, tmp_path, old, new, message
):
    bad = _edit(tuned[1], tmp_path / "bad.gains.toml", old, new)
    done = drumc("preview", score, "--gains", bad, "-o", tmp_path / "out")
    assert done.returncode == 2
    assert str(bad) in done.stderr and message in done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())
    # tune --arm reads the file it would keep arms from the same way, and writes nothing.
    target = tmp_path / "hands.gains.toml"
    shutil.copy(bad, target)
    done = drumc("tune", score, "--arm", "L", "-o", tmp_path, "--evaluations", "2")
    assert done.returncode == 2 and message in done.stderr and str(target) in done.stderr
    assert "Traceback" not in done.stderr
    assert target.read_text() == bad.read_text()


def test_one_file_for_the_other_kind_of_score_is_refused(tuned, score, tmp_path):
    one = tmp_path / "one.drum"
    one.write_text('orchestra "rdp"\nhome 0rad\ni 0.5s single\n')
    done = drumc("preview", one, "--gains", tuned[1])
    assert done.returncode == 2
    assert done.stderr.strip() == (
        f"error: {tuned[1]} holds a gain table per arm (arms R, L, K), for a kit score; "
        "this score plays one stick"
    )
    # tune --arm will not merge into a single table (nor overwrite it).
    single = tmp_path / "hands.gains.toml"
    single.write_text(format_gains(load_gain_file(tuned[1]).arms["L"], "one table"))
    before = single.read_text()
    done = drumc("tune", score, "--arm", "R", "-o", tmp_path, "--evaluations", "2")
    assert done.returncode == 2 and "is one gain table for every arm alike" in done.stderr
    assert single.read_text() == before


def test_build_writes_each_arms_own_gain_schedule(tuned, score, kit, tmp_path):
    assert main(["build", str(score), "-o", str(tmp_path), "--only", "csv",
                 "--gains", str(tuned[1])]) == 0  # fmt: skip
    tables = load_gain_file(tuned[1]).arms
    for name, arm_compilation in kit.arms.items():
        with open(tmp_path / f"hands.{name}.csv", newline="") as handle:
            rows = list(csv.DictReader(handle))
        got = np.array([[float(r[k]) for k in ("kp", "ki", "kd")] for r in rows])
        np.testing.assert_allclose(got, gain_schedule(arm_compilation.stream, tables[name]))
