"""A kit: arms and drums in the orchestra, R/L/arm=/on= and sticking auto in the score,
each arm compiled on its own, per-arm files and the kit-wide onsets."""

import csv
import hashlib
import json
import math
import sys
from pathlib import Path

import pytest

from drumc.compiler import compile_score
from drumc.ensemble import KitCompilation
from drumc.errors import DrumcError
from drumc.frontend import load_program, program_from_text
from drumc.lang.resolve import find_orchestra, load_orchestra

sys.path.insert(0, str(Path(__file__).parent))
from cli_run import drumc  # noqa: E402
from recheck import arm_problems  # noqa: E402

KIT = load_orchestra(find_orchestra("kit", None))
HEAD = 'orchestra "kit"\n'


def compile_text(text: str, tmp_path: Path) -> KitCompilation:
    path = tmp_path / "k.drum"
    path.write_text(HEAD + text)
    compilation = compile_score(path)
    assert isinstance(compilation, KitCompilation)
    return compilation


def errors_of(text: str) -> list[str]:
    with pytest.raises(DrumcError) as info:
        program_from_text(HEAD + text, "k.drum", KIT)
    return [str(e) for e in getattr(info.value, "errors", [info.value])]


def test_head_angle_from_the_height_under_the_arm():
    kit = KIT.kit
    # θ = −asin(h/x); the Mini-ball's pivot is 0.27 m from its tip, the beater's 0.20 m.
    assert kit.head("R", "snare") == pytest.approx(-math.asin(0.07 / 0.27), abs=1e-12)
    assert kit.head("R", "snare") == pytest.approx(-0.2623, abs=1e-4)  # thesis Table 1
    assert kit.head("R", "hihat") == pytest.approx(-math.asin(0.06 / 0.27), abs=1e-12)
    assert kit.head("L", "snare") == pytest.approx(-math.asin(0.068 / 0.27), abs=1e-12)
    assert kit.head("K", "kick") == pytest.approx(-math.asin(0.09 / 0.20), abs=1e-12)


def test_kit_orchestra_declares_hands_and_pedal():
    kit = KIT.kit
    assert list(kit.arms) == ["R", "L", "K"]
    assert kit.arms["R"].drums[0] == "snare" and "ride" in kit.arms["R"].drums
    assert "ride" not in kit.arms["L"].drums
    assert kit.arms["K"].drums == ("kick",)
    assert kit.arms["K"].controller.name == "kick_pedal"
    assert kit.sound("kick").note == 36 and kit.sound("hihat").voice == "hihat_closed"


def test_notes_name_arm_and_drum():
    program = program_from_text(
        HEAD + "i 1s single L on=tom_hi\ni 2s single arm=K\n", "k.drum", KIT
    )
    (a, b) = program.notes
    assert (a.arm, a.drum) == ("L", "tom_hi")
    assert (b.arm, b.drum) == ("K", None)  # the arm's first drum, decided by sticking


def test_unknown_arm_is_an_error_at_its_column():
    (message,) = errors_of("i 1s single arm=Q\n")
    assert message.startswith("k.drum:2:17: error: unknown arm 'Q'")


def test_drum_out_of_reach_is_an_error_naming_who_reaches_it():
    (message,) = errors_of("i 1s single L on=ride\n")
    assert "k.drum:2:18: error: arm 'L' cannot reach drum 'ride'" in message
    assert "play it with R" in message


def test_two_arms_on_one_note_is_an_error():
    (message,) = errors_of("i 1s single R L\n")
    assert "one arm" in message


def test_arm_on_a_single_stick_orchestra_is_an_error():
    with pytest.raises(DrumcError, match="declares no arms"):
        program_from_text("i 1s single on=snare\n", "x.drum")


def test_sticking_auto_alternates_and_takes_the_free_hand(tmp_path):
    # Snare notes 0.3 s apart: one hand's single lasts 0.454 s, so they must alternate.
    notes = "".join(f"i {0.5 + 0.3 * k:.1f}s single\n" for k in range(6))
    c = compile_text("sticking auto\n" + notes, tmp_path)
    assert [n.arm for n in c.program.notes] == ["R", "L", "R", "L", "R", "L"]
    assert all(n.auto for n in c.program.notes)
    # R busy with a long stroke: the next two auto notes go to L, then R is free again.
    c = compile_text(
        "sticking auto\ni 0.5s gravity_p R\ni 1.0s single\ni 2.0s single\ni 6.0s single\n", tmp_path
    )
    assert [n.arm for n in c.program.notes] == ["R", "L", "L", "R"]


def test_written_sticking_takes_the_first_arm_that_reaches(tmp_path):
    c = compile_text("i 0.5s single\ni 0.5s single on=kick\n", tmp_path)
    assert [(n.arm, n.drum, n.auto) for n in c.program.notes] == [
        ("R", "snare", False),
        ("K", "kick", False),
    ]


def test_timeline_says_what_sticking_auto_chose(tmp_path):
    path = tmp_path / "k.drum"
    path.write_text(HEAD + "sticking auto\ni 0.5s single\ni 0.8s single\n")
    out = drumc("check", path, "--timeline").stdout
    assert "arm=R (auto) on=snare" in out and "arm=L (auto) on=snare" in out


def test_each_arm_meets_each_drum_at_its_own_head(tmp_path):
    c = compile_text("i 0.5s single R on=hihat\ni 1.5s single R on=tom_floor\n", tmp_path)
    onsets = c.arms["R"].stream.onsets
    assert [o.drum for o in onsets] == ["hihat", "tom_floor"]
    assert onsets[0].head == pytest.approx(KIT.kit.head("R", "hihat"), abs=1e-9)
    assert onsets[1].head == pytest.approx(KIT.kit.head("R", "tom_floor"), abs=1e-9)
    # The stick reaches the hi-hat sooner than the lower floor tom: the drop is shorter.
    assert onsets[0].time - 0.5 < onsets[1].time - 1.5


def test_every_arm_spans_the_whole_piece(tmp_path):
    c = compile_text("i 0.5s single R\ni 3s gravity_mf L\n", tmp_path)
    lengths = {len(a.stream.angles) for a in c.arms.values()}
    assert len(lengths) == 1
    assert c.arms["K"].stream.onsets == () and set(c.arms["K"].stream.angles) == {0.0}


def test_build_writes_per_arm_files_and_kit_onsets(tmp_path):
    score = Path("scores/examples/kit.drum").resolve()
    result = drumc("build", score, "-o", tmp_path, "--no-plot", "--no-rosbag", "--no-mat")
    assert result.returncode == 0, result.stderr
    for arm in ("R", "L", "K"):
        for suffix in (".angles.txt", ".controller.txt", ".csv", ".trajectory.yaml"):
            assert (tmp_path / f"kit.{arm}{suffix}").is_file()
    assert not (tmp_path / "kit.angles.txt").exists()
    with open(tmp_path / "kit.onsets.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == [
        "time_s",
        "speed_rad_s",
        "note",
        "stroke",
        "line",
        "column",
        "arm",
        "drum",
    ]
    assert {r["drum"] for r in rows} >= {"hihat", "snare", "kick", "crash"}
    assert {(r["arm"], r["drum"]) for r in rows if r["drum"] == "kick"} == {("K", "kick")}
    manifest = json.loads((tmp_path / "kit.manifest.json").read_text())
    assert manifest["arms"]["L"]["joint"] == "left_hand"
    assert "kit.L.angles.txt" in manifest["arms"]["L"]["files"]
    assert set(manifest["outputs"]) >= {"kit.R.angles.txt", "kit.onsets.csv", "kit.mid", "kit.wav"}
    assert arm_problems(tmp_path, "kit") == {"R": [], "L": [], "K": []}
    # The outputs are written side by side and hashed where written: every file the
    # build wrote is in the manifest with its own size and sha256, and no other.
    written = {p.name for p in tmp_path.iterdir()} - {"kit.manifest.json"}
    assert set(manifest["outputs"]) == written
    for name, entry in manifest["outputs"].items():
        data = (tmp_path / name).read_bytes()
        assert entry == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def test_bad_kit_score_exits_2_and_writes_nothing(tmp_path):
    score = tmp_path / "bad.drum"
    score.write_text(HEAD + "i 1s single L on=ride\n")
    out = tmp_path / "out"
    result = drumc("build", score, "-o", out)
    assert result.returncode == 2
    assert "bad.drum:2:18: error: arm 'L' cannot reach drum 'ride'" in result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists() or not any(out.iterdir())


def test_single_stick_scores_keep_their_pipeline():
    program = load_program("scores/examples/tour.drum")
    assert program.kit is None and all(n.arm is None for n in program.notes)


def test_unknown_drum_in_an_arm_is_an_orchestra_error(tmp_path):
    orc = tmp_path / "two.orc"
    orc.write_text('include "rdp"\narm A drums=[snare]\narm B drums=[bongo 5cm]\n')
    with pytest.raises(DrumcError, match="two.orc:3:14: error: unknown drum 'bongo'"):
        load_orchestra(orc)


def test_arms_at_different_rates_last_equally_long(tmp_path):
    # A pedal at 500 Hz beside 1 kHz hands: every arm is padded to the same duration
    # (not the same number of samples), so the streams end together.
    kit_orc = find_orchestra("kit", None).read_text(encoding="utf-8")
    slow = kit_orc.replace("controller pedal rate=1000Hz", "controller pedal rate=500Hz")
    assert slow != kit_orc
    (tmp_path / "kit500.orc").write_text(slow, encoding="utf-8")
    score = tmp_path / "two_rates.drum"
    score.write_text(
        'orchestra "kit500"\ntempo 120\ni 1:1 single R\ni 1:2 single K\ni 2:1 single L\n',
        encoding="utf-8",
    )
    compilation = compile_score(score)
    assert isinstance(compilation, KitCompilation)
    rates = {name: arm.stream.rate for name, arm in compilation.arms.items()}
    assert rates == {"R": 1000, "L": 1000, "K": 500}
    seconds = {name: arm.stream.length / arm.stream.rate for name, arm in compilation.arms.items()}
    for a in seconds:  # equal to within a sample period (each ends on its own grid)
        for b in seconds:
            assert abs(seconds[a] - seconds[b]) < 1 / min(rates[a], rates[b]), seconds
