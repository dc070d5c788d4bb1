"""`drumc fit` as a user runs it: a synthesized WAV, --json, -o stroke.orc used by a score,
--onsets, and bad inputs (exit 2, one error, nothing written)."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from drumc.cli import main

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
from cli_run import drumc
from recordings import RATE, recording  # noqa: E402


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    folder = tmp_path_factory.mktemp("take")
    samples, truth = recording(0.84, 60.0, 0.3, seed=21)
    sf.write(folder / "take 1.wav", samples, RATE, subtype="PCM_16")
    return folder / "take 1.wav", truth


def test_json_members_are_numbers_near_the_truth(take):
    path, truth = take
    done = drumc("fit", str(path), "--json", "--trigger", repr(truth.silence))
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    for key in ("restitution", "grip", "theta0", "omega0", "latency_s", "rms_residual_s"):
        assert isinstance(doc[key], float), key
    assert set(doc["uncertainties"]) == {"restitution", "grip", "theta0", "omega0", "latency_s"}
    assert doc["uncertainties"]["omega0"] is None and doc["fixed"] == ["omega0"]
    assert doc["restitution"] == pytest.approx(0.84, abs=0.01)
    assert doc["latency_s"] == pytest.approx(truth.latency, abs=1e-3)
    assert len(doc["residuals_s"]) == len(doc["onsets"]) >= 15
    assert all(abs(r) < 1e-3 for r in doc["residuals_s"])
    assert doc["onsets"][0]["level"] > doc["onsets"][-1]["level"] > 0


def test_the_written_orchestra_plays_in_a_score(take, tmp_path):
    path, truth = take
    code = main(
        [
            "fit",
            str(path),
            "-o",
            str(tmp_path / "stroke.orc"),
            "--name",
            "learned",
            "--plot",
            str(tmp_path / "fit.png"),
        ]
    )
    assert code == 0
    text = (tmp_path / "stroke.orc").read_text()
    assert "stroke learned " in text and "restitution=0.8" in text
    assert (tmp_path / "fit.png").stat().st_size > 10_000
    (tmp_path / "piece.drum").write_text('orchestra "stroke.orc"\ni 1s learned\ni 4s learned\n')
    done = drumc("check", "piece.drum", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("OK")


def test_the_text_report_prints_values_uncertainties_and_every_residual(take, capsys):
    path, truth = take
    assert main(["fit", str(path)]) == 0
    out = capsys.readouterr().out
    assert "restitution" in out and "±" in out and "omega0       0.000 rad/s (fixed)" in out
    rows = [line for line in out.splitlines() if line.strip()[:1].isdigit()]
    assert len(rows) >= 15


def test_onset_lists_fit_like_recordings(tmp_path):
    from drumc.fit.onsets import detect_onsets
    from drumc.fit.recording import Recording

    samples, truth = recording(0.88, 20.0, 0.25, seed=5)
    onsets = detect_onsets(Recording(samples.astype(float), RATE, "x"))
    rows = "\n".join(f"{t:.7f}" for t in onsets.times)
    (tmp_path / "piezo.csv").write_text("time_s\n" + rows + "\n")
    done = drumc("fit", "--onsets", str(tmp_path / "piezo.csv"), "--json")
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    assert doc["restitution"] == pytest.approx(0.88, abs=0.01)
    assert doc["sample_rate_hz"] is None


def _bad_inputs(folder: Path) -> dict[str, Path]:
    samples, _ = recording(0.85, 30.0, 0.25, seed=8)
    other, _ = recording(0.8, 0.0, 0.2, seed=9, silence=0.3)
    files = {
        "empty": ("empty.wav", np.zeros(0)),
        "silence": ("silence.wav", np.zeros(RATE)),
        "two strokes": ("two.wav", np.concatenate([samples, other])),
        "clipped": ("clipped.wav", np.clip(8 * samples, -1, 1)),
    }
    out = {}
    for what, (name, data) in files.items():
        sf.write(folder / name, data, RATE, subtype="PCM_16")
        out[what] = folder / name
    (folder / "text.wav").write_text("hello, not audio\n")
    out["not audio"] = folder / "text.wav"
    return out


@pytest.mark.parametrize(
    "what, message",
    [
        ("empty", "holds no samples"),
        ("silence", "no stroke detected"),
        ("two strokes", "several strokes"),
        ("clipped", "is clipped"),
        ("not audio", "cannot read recording"),
    ],
)
def test_bad_recordings_are_one_error_exit_2_and_write_nothing(tmp_path, what, message):
    path = _bad_inputs(tmp_path)[what]
    out = tmp_path / "out"
    done = drumc("fit", str(path), "-o", str(out / "s.orc"), "-o", str(out / "s.png"))
    assert done.returncode == 2
    assert done.stderr.startswith("error: ") and message in done.stderr
    assert "Traceback" not in done.stderr
    assert not out.exists()


def test_usage_errors(tmp_path, take):
    path, _ = take
    for args, message in [
        ((), "either a RECORDING or --onsets"),
        ((str(path), "-o", "x.txt"), "write an orchestra (.orc) or a plot"),
        ((str(path), "--omega0", "fast"), "--omega0 takes a number"),
        ((str(path), "--name", "9lives", "-o", str(tmp_path / "a.orc")), "not a playable"),
    ]:
        done = drumc("fit", *args)
        assert done.returncode == 2 and message in done.stderr, (args, done.stderr)
