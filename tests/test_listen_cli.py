"""The real `drumc listen-test` command: exit codes, stdout, stderr."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from drumc import cli

DATA = Path(__file__).parent / "data" / "listen"
SCORES = Path(__file__).parents[1] / "scores" / "listen"


def run(capsys, *argv):
    code = cli.main(["listen-test", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_analyze_json_has_the_welch_member(capsys):
    code, out, _ = run(
        capsys,
        "analyze",
        str(DATA / "thesis_responses.csv"),
        "--key",
        str(DATA / "thesis_key.csv"),
        "--json",
        "--runs",
        "2000",
        "--seed",
        "5",
        "--bounds",
        "0.45,0.55",
    )
    assert code == 0
    report = json.loads(out)
    assert {"t", "df", "p"} <= set(report["welch"])
    assert report["welch"]["runs"] == 2000 and report["welch"]["seed"] == 5
    assert report["equivalence"]["bounds"] == [0.45, 0.55]


def test_analyze_text_states_the_caveat(capsys):
    code, out, _ = run(
        capsys,
        "analyze",
        str(DATA / "thesis_responses.csv"),
        "--key",
        str(DATA / "thesis_key.csv"),
        "--runs",
        "500",
    )
    assert code == 0
    assert "Thesis test (Welch" in out and "equivalence NOT shown" in out
    assert "trials needed for TOST" in out


def test_analyze_bad_input_exits_2_with_file_line(capsys, tmp_path):
    bad = tmp_path / "r.csv"
    bad.write_text("participant,trial,answer,confidence,similarity\nL01,1,Q,3,3\n")
    code, out, err = run(capsys, "analyze", str(bad), "--key", str(DATA / "thesis_key.csv"))
    assert code == 2 and out == ""
    assert f"{bad}:2:7: error: answer: 'Q' is not A or B" in err
    assert "Traceback" not in err


def test_bad_bounds_are_rejected_by_argparse(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["listen-test", "analyze", "x.csv", "--key", "k.csv", "--bounds", "0.6,0.4"])
    assert info.value.code == 2
    assert "LO < 0.5 < HI" in capsys.readouterr().err


def test_export_the_shipped_example_plan_in_a_subprocess(tmp_path):
    # The example plan refers to WAVs written by its companion script.
    plan = tmp_path / "example.toml"
    plan.write_text((SCORES / "example.toml").read_text())
    subprocess.run(
        [sys.executable, str(SCORES / "make_example_recordings.py"), str(tmp_path)], check=True
    )
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "drumc.cli",
            "listen-test",
            "export",
            str(plan),
            "-o",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert "exported 4 pairs for 8 participants" in done.stdout
    assert (tmp_path / "out" / "answer_key.csv").is_file()


def test_export_missing_plan_exits_2(capsys, tmp_path):
    code, _, err = run(capsys, "export", str(tmp_path / "none.toml"), "-o", str(tmp_path / "o"))
    assert code == 2 and "plan file not found" in err
