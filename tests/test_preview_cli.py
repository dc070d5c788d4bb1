"""`drumc preview` and `drumc tune` run as a user would, and bad plant files."""

import csv
import json
from pathlib import Path

import pytest
from cli_run import drumc

from drumc.commands import preview as preview_command
from drumc.compiler import compile_file_full
from drumc.errors import DrumcError, ParameterError
from drumc.preview import default_plant, default_plant_path, load_gains, load_plant, preview
from drumc.preview.plant import FIELDS

SCORE = """\
orchestra "rdp"
home 0rad
i 0.5s   single
i +0.4s  single stretch=0.8
i +0.4s  gravity_f
"""


@pytest.fixture
def score(tmp_path):
    path = tmp_path / "piece.drum"
    path.write_text(SCORE, encoding="utf-8")
    return path


def plant_file(tmp_path, old: str, new: str) -> Path:
    text = default_plant_path().read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "arm.plant.toml"
    path.write_text(text.replace(old, new), encoding="utf-8")
    return path


def test_preview_prints_a_report_and_exits_0(score):
    done = drumc("preview", score)
    assert done.returncode == 0, done.stderr
    assert "first impacts: 3 of 3 notes struck, 0 missed" in done.stdout
    assert "tracking error: RMS" in done.stdout


def test_json_has_exactly_notes_and_summary(score):
    done = drumc("preview", score, "--json")
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert set(report) == {"notes", "summary"}
    assert len(report["notes"]) == 3
    for note in report["notes"]:
        for key in ("note", "line", "stroke", "hit", "lag_ms", "speed_ratio", "saturated_ms"):
            assert key in note
    assert [n["line"] for n in report["notes"]] == [3, 4, 5]
    for key in ("tracking_rms_rad", "max_error_rad", "max_error_at_s", "misses",
                "worst_lag_ms", "saturated_ms", "unstable"):  # fmt: skip
        assert key in report["summary"]
    assert report["summary"]["unstable"] is False and report["summary"]["misses"] == 0


def test_strict_exits_2_on_a_miss_and_json_nulls_its_lag(score):
    done = drumc("preview", score, "--torque-limit", "0.001", "--json", "--strict")
    assert done.returncode == 2
    report = json.loads(done.stdout)
    missed = [n for n in report["notes"] if n["hit"] is False]
    assert missed and all(n["lag_ms"] is None and n["speed_ratio"] is None for n in missed)
    assert "missed" in done.stderr and "Traceback" not in done.stderr
    assert drumc("preview", score, "--torque-limit", "0.001").returncode == 0


def test_unstable_gains_from_the_flags_are_reported_not_10_to_the_300(score, tmp_path):
    done = drumc("preview", score, "--kp", "5000", "--json")
    assert done.returncode == 0
    assert json.loads(done.stdout)["summary"]["unstable"] is True
    assert drumc("preview", score, "--kp", "5000", "--strict").returncode == 2
    # Without the torque limit the loop diverges: the run stops and says where.
    free = plant_file(tmp_path, "# [model]", "[model]\nsaturation = false\n# [model]")
    done = drumc("preview", score, "--plant", free, "--kp", "5000")
    assert done.returncode == 0
    assert "UNSTABLE: the loop diverged at" in done.stdout
    summary = json.loads(drumc("preview", score, "--plant", free, "--kp", "5000",
                               "--json").stdout)["summary"]  # fmt: skip
    assert summary["diverged"] is True and summary["max_error_rad"] < 20


def test_output_folder_gets_the_tracked_csv_and_the_plot(score, tmp_path):
    out = tmp_path / "out"
    done = drumc("preview", score, "-o", out, "--feedforward")
    assert done.returncode == 0, done.stderr
    with open(out / "piece.tracked.csv", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == list(preview_command.files.CSV_COLUMNS)
    assert len(rows) == len(compile_file_full(score).stream.angles)
    assert any(float(r["feedforward_nm"]) != 0 for r in rows)
    assert (out / "piece.preview.png").stat().st_size > 10_000


def test_without_matplotlib_the_csv_is_still_written(score, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(preview_command.files, "have_matplotlib", lambda: False)
    result = preview(compile_file_full(score), default_plant())
    written = preview_command.write_outputs({"piece": result}, tmp_path / "o")
    assert [p.name for p in written] == ["piece.tracked.csv"]
    assert "pip install 'drumc[plot]'" in capsys.readouterr().err


def test_tune_writes_a_gain_table_that_preview_reads(score, tmp_path):
    done = drumc("tune", score, "-o", tmp_path, "--evaluations", "8")
    assert done.returncode == 0, done.stderr
    assert "whole score: misses" in done.stdout
    table = load_gains(tmp_path / "piece.gains.toml")
    assert set(table.figures["summary"]) == {"before", "after"}
    assert set(table.strokes) <= {"single", "gravity_f"}
    after = table.figures["summary"]["after"]
    shown = json.loads(drumc("preview", score, "--gains", tmp_path / "piece.gains.toml",
                             "--json").stdout)["summary"]  # fmt: skip
    # The table keeps its figures to 6 decimals.
    assert shown["first_hit_lag_rms_ms"] == pytest.approx(after["first_hit_lag_rms_ms"], abs=1e-6)
    assert shown["tracking_rms_rad"] == pytest.approx(after["tracking_rms_rad"], abs=1e-6)


BAD = [
    (
        "mount_inertia_kg_m2 = 5.0e-5",
        "mount_inertia_kg_m2 = -1e-4",
        "[load] mount_inertia_kg_m2 must be in [0, 1]",
    ),
    ("torque_limit_nm = 0.19", "torque_limit_nm = 0", "[motor] torque_limit_nm must be in (0,"),
    ("efficiency = 0.9", "efficiency = 1.5", "[drive] efficiency must be in (0, 1]"),
    ("delay_s = 0.001", "delay_s = 0.0015", "[loop] delay_s must be a whole number of loop ticks"),
    ("gear_ratio = 3.0", 'gear_ratio = "three"', "[drive] gear_ratio must be a number"),
    (
        "coulomb_friction_nm",
        "coulomb_fricton_nm",
        "hint: did you mean 'coulomb_friction_nm'?",
    ),
    ("feedforward = false", "feedforward = 1", "[pid] feedforward must be true or false"),
]


@pytest.mark.parametrize("old, new, message", BAD)
def test_a_bad_plant_file_is_one_clear_error_naming_the_field(score, tmp_path, old, new, message):
    path = plant_file(tmp_path, old, new)
    done = drumc("preview", score, "--plant", path)
    assert done.returncode == 2
    assert message in done.stderr
    assert "Traceback" not in done.stderr
    if "unknown" not in message and "whole number" not in message:
        assert f"{path}:" in done.stderr  # with the line, where the key is in the text


def test_a_missing_field_is_named(tmp_path):
    path = plant_file(tmp_path, "rotor_inertia_kg_m2 = 1.3e-5\n", "")
    with pytest.raises(ParameterError, match=r"missing \[motor\] rotor_inertia_kg_m2"):
        load_plant(path)


def test_unstable_gains_in_a_plant_file_are_an_error(score, tmp_path):
    path = plant_file(tmp_path, "kp_nm_per_rad = 8.0", "kp_nm_per_rad = 5000.0")
    done = drumc("preview", score, "--plant", path)
    assert done.returncode == 2
    assert "[pid]: the gains kp=5000" in done.stderr and "unstable" in done.stderr
    assert "Traceback" not in done.stderr


def test_every_shipped_value_is_valid_and_commented():
    text = default_plant_path().read_text(encoding="utf-8")
    plant = load_plant(default_plant_path())
    assert plant.rate == 1000 and plant.feedforward is False
    lines = text.splitlines()
    for field in FIELDS:
        at = next(i for i, line in enumerate(lines) if line.startswith(field.key + " "))
        block = []  # the lines above the key, up to a blank line
        while at > 0 and lines[at - 1].strip():
            at -= 1
            block.append(lines[at])
        assert any(line.startswith("#") for line in block), f"{field.key}: no source given"


def test_flags_are_checked_like_the_file(score):
    done = drumc("preview", score, "--torque-limit", "-1")
    assert done.returncode == 2 and "--torque-limit must be in (0," in done.stderr
    with pytest.raises(DrumcError):
        load_plant("/no/such/file.toml")
