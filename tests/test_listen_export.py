"""`listen-test export`: the folders, the design, the audio and the refusals."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pyloudnorm
import pytest
import soundfile as sf

from drumc import frontend, library
from drumc.errors import DrumcError
from drumc.listen.analyze import analyze
from drumc.listen.export import export
from drumc.listen.responses import load_trials

RATE = 44100


def bounces(times, amps, seed, seconds=1.5, rate=RATE, channels=1) -> np.ndarray:
    """(n,) or (n, channels) decaying noise bursts: a stand-in for a recording."""
    rng = np.random.default_rng(seed)
    n = int(seconds * rate)
    out = np.zeros(n)
    for t, a in zip(times, amps, strict=True):
        i = int(t * rate)
        m = min(n - i, 3000)
        out[i : i + m] += a * rng.standard_normal(m) * np.exp(-np.arange(m) / 500)
    return out if channels == 1 else np.repeat(out[:, None], channels, axis=1)


def make_recordings(folder: Path, pairs: int = 3) -> None:
    for k in range(pairs):
        sf.write(folder / f"h{k}.wav", 0.1 * bounces([0.1, 0.3, 0.45], [1, 0.6, 0.3], k), RATE)
        sf.write(
            folder / f"r{k}.wav", 0.03 * bounces([0.1, 0.28, 0.4], [1, 0.5, 0.2], 10 + k), RATE
        )


def write_plan(
    folder: Path,
    body: str,
    participants: int = 6,
    seed: int | None = 7,
    level: str = 'rule = "loudness"\ntarget_lufs = -30',
) -> Path:
    head = f"participants = {participants}\n" + ("" if seed is None else f"seed = {seed}\n")
    plan = folder / "plan.toml"
    plan.write_text(f"{head}\n[level]\n{level}\n\n{body}")
    return plan


def wav_pairs(n: int = 3, kinds=("only_gravity", "low_to_high", "only_gravity")) -> str:
    return "".join(
        f'[[pair]]\nid = "p{k}"\nstroke_type = "{kinds[k]}"\n'
        f'human = "h{k}.wav"\nrobot = "r{k}.wav"\n\n'
        for k in range(n)
    )


def read_key(out: Path) -> list[dict]:
    with (out / "answer_key.csv").open() as handle:
        return list(csv.DictReader(handle))


@pytest.fixture
def exported(tmp_path):
    make_recordings(tmp_path)
    summary = export(write_plan(tmp_path, wav_pairs()), tmp_path / "out")
    return tmp_path, tmp_path / "out", summary


def test_layout_names_and_key(exported):
    _, out, summary = exported
    assert sorted(p.name for p in out.iterdir()) == [
        "P01",
        "P02",
        "P03",
        "P04",
        "P05",
        "P06",
        "answer_key.csv",
        "export_log.json",
    ]
    for folder in out.glob("P0*"):
        wavs = sorted(p.name for p in folder.glob("*.wav"))
        assert wavs == [f"trial{t:02d}-{s}.wav" for t in (1, 2, 3) for s in "AB"]
        assert all(re.fullmatch(r"trial\d\d-[AB]\.wav", w) for w in wavs)
        assert (folder / "playlist.m3u").read_text().splitlines()[2] == "trial01-A.wav"
        sheet = (folder / "responses.csv").read_text().splitlines()
        assert sheet[0] == "participant,trial,answer,confidence,similarity"
        assert sheet[1] == f"{folder.name},1,,,"
    key = read_key(out)
    assert len(key) == 18 and summary.seed == 7 and summary.notes == ()
    assert list(key[0]) == ["participant", "trial", "human", "stroke_type", "pair"]


def test_counterbalanced_and_shuffled(exported):
    _, out, _ = exported
    key = read_key(out)
    for pair in ("p0", "p1", "p2"):
        sides = [r["human"] for r in key if r["pair"] == pair]
        assert sides.count("A") == sides.count("B") == 3
    orders = {
        tuple(r["pair"] for r in key if r["participant"] == p)
        for p in {r["participant"] for r in key}
    }
    assert all(sorted(o) == ["p0", "p1", "p2"] for o in orders)
    assert len(orders) > 1


def test_human_files_are_the_recordings_at_the_target_loudness(exported):
    folder, out, _ = exported
    meter = pyloudnorm.Meter(RATE)
    for row in read_key(out)[:6]:
        k = row["pair"][1]
        human, _ = sf.read(
            out / row["participant"] / f"trial{int(row['trial']):02d}-{row['human']}.wav"
        )
        other = "B" if row["human"] == "A" else "A"
        robot, _ = sf.read(out / row["participant"] / f"trial{int(row['trial']):02d}-{other}.wav")
        original, _ = sf.read(folder / f"h{k}.wav")
        assert np.corrcoef(human, original)[0, 1] > 0.99999
        assert np.corrcoef(robot, original)[0, 1] < 0.5
        assert meter.integrated_loudness(human) == pytest.approx(-30, abs=0.05)
        assert meter.integrated_loudness(robot) == pytest.approx(-30, abs=0.05)


def test_seed_determines_the_design(tmp_path):
    make_recordings(tmp_path)
    plan = write_plan(tmp_path, wav_pairs(), seed=11)
    export(plan, tmp_path / "a")
    export(plan, tmp_path / "b")
    export(write_plan(tmp_path, wav_pairs(), seed=12), tmp_path / "c")
    assert read_key(tmp_path / "a") == read_key(tmp_path / "b")
    assert read_key(tmp_path / "a") != read_key(tmp_path / "c")
    assert (tmp_path / "a/P01/trial01-A.wav").read_bytes() == (
        tmp_path / "b/P01/trial01-A.wav"
    ).read_bytes()


def test_missing_seed_is_drawn_and_logged(tmp_path):
    make_recordings(tmp_path)
    summary = export(write_plan(tmp_path, wav_pairs(), seed=None), tmp_path / "out")
    log = (tmp_path / "out" / "export_log.json").read_text()
    assert f'"seed": {summary.seed}' in log


def test_fixed_gain_rule(tmp_path):
    make_recordings(tmp_path)
    plan = write_plan(tmp_path, wav_pairs(), level='rule = "gain"\ngain_db = 6')
    export(plan, tmp_path / "out")
    row = next(r for r in read_key(tmp_path / "out") if r["pair"] == "p0")
    got, _ = sf.read(
        tmp_path / "out" / row["participant"] / f"trial{int(row['trial']):02d}-{row['human']}.wav"
    )
    original, _ = sf.read(tmp_path / "h0.wav")
    assert np.max(np.abs(got - original * 10 ** (6 / 20))) < 2e-6  # 24-bit quantisation


def test_odd_participants_and_stereo(tmp_path):
    for k in range(2):
        sf.write(tmp_path / f"h{k}.wav", 0.1 * bounces([0.1], [1], k, channels=2), RATE)
        sf.write(tmp_path / f"r{k}.wav", 0.1 * bounces([0.1], [1], 5 + k, channels=2), RATE)
    summary = export(write_plan(tmp_path, wav_pairs(2), participants=5), tmp_path / "out")
    assert any("odd" in n for n in summary.notes)
    sides = [r["human"] for r in read_key(tmp_path / "out") if r["pair"] == "p0"]
    assert abs(sides.count("A") - sides.count("B")) == 1
    assert sf.info(tmp_path / "out/P01/trial01-A.wav").channels == 2


def test_rendered_onsets_side_takes_the_partners_length(tmp_path):
    make_recordings(tmp_path, 1)
    (tmp_path / "hits.csv").write_text("time_s,speed_rad_s\n0.2,3.0\n0.5,1.5\n")
    body = (
        '[[pair]]\nid = "x"\nstroke_type = "g"\nhuman = "h0.wav"\n'
        'robot = { onsets = "hits.csv", delay = 0.1 }\n'
    )
    export(write_plan(tmp_path, body, participants=2), tmp_path / "out")
    row = read_key(tmp_path / "out")[0]
    robot = "B" if row["human"] == "A" else "A"
    audio, rate = sf.read(tmp_path / "out" / row["participant"] / f"trial01-{robot}.wav")
    assert len(audio) == len(sf.read(tmp_path / "h0.wav")[0])
    first = np.argmax(np.abs(audio) > 0.05 * np.abs(audio).max()) / rate
    assert first == pytest.approx(0.3, abs=0.003)  # impact at 0.2 s + 0.1 s delay


def test_library_stroke_side(tmp_path):
    make_recordings(tmp_path, 1)
    body = (
        '[[pair]]\nid = "x"\nstroke_type = "g"\nhuman = "h0.wav"\n'
        'robot = { stroke = "gravity_f", snares = false }\n'
    )
    export(write_plan(tmp_path, body, participants=2), tmp_path / "out")
    row = read_key(tmp_path / "out")[0]
    robot = "B" if row["human"] == "A" else "A"
    audio, rate = sf.read(tmp_path / "out" / row["participant"] / f"trial01-{robot}.wav")
    first_impact = library.simulate(frontend.rdp_strokes()["gravity_f"]).impact_times[0]
    first = np.argmax(np.abs(audio) > 0.05 * np.abs(audio).max()) / rate
    assert first == pytest.approx(first_impact, abs=0.003)


def test_duration_pads_and_trims(tmp_path):
    make_recordings(tmp_path, 2)
    plan = write_plan(tmp_path, wav_pairs(2), participants=2)
    plan.write_text("duration = 1.0\n" + plan.read_text())
    export(plan, tmp_path / "out")
    assert sf.info(tmp_path / "out/P01/trial01-A.wav").frames == RATE


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: (d / "h1.wav").unlink(), "file not found"),
        (lambda d: (d / "h1.wav").write_text("not audio"), "cannot read"),
        (lambda d: sf.write(d / "r2.wav", np.zeros(48000), 48000), "is 48000 Hz"),
    ],
)
def test_bad_audio_fails_before_writing(tmp_path, edit, message):
    make_recordings(tmp_path)
    edit(tmp_path)
    with pytest.raises(DrumcError, match=message):
        export(write_plan(tmp_path, wav_pairs()), tmp_path / "out")
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_dir()) == []


def test_plan_errors_are_collected_with_lines(tmp_path):
    make_recordings(tmp_path)
    body = (
        wav_pairs(2) + '[[pair]]\nid = "p1"\nstroke_type = "g"\nhuman = "h2.wav"\n'
        'robot = "r2.wav"\ncolour = "red"\n'
    )
    plan = write_plan(tmp_path, body, participants=0)
    with pytest.raises(DrumcError) as info:
        export(plan, tmp_path / "out")
    text = info.value.format()
    assert "plan.toml:1:1: error: participants must be a whole number in 1..1,000" in text
    assert "plan.toml:21:1: error: duplicate pair id 'p1'" in text
    assert "unknown key 'colour'" in text
    assert not (tmp_path / "out").exists()


def test_toml_syntax_error_has_a_position(tmp_path):
    plan = tmp_path / "plan.toml"
    plan.write_text("participants = 3\nseed = = 4\n")
    with pytest.raises(DrumcError) as info:
        export(plan, tmp_path / "out")
    assert info.value.format().startswith(f"{plan}:2:")


def test_clipping_is_an_error(tmp_path):
    make_recordings(tmp_path)
    plan = write_plan(tmp_path, wav_pairs(), level='rule = "gain"\ngain_db = 30')
    with pytest.raises(DrumcError, match="exceeds peak_dbfs"):
        export(plan, tmp_path / "out")


def test_existing_output_needs_force(exported):
    folder, out, _ = exported
    with pytest.raises(DrumcError, match="--force"):
        export(folder / "plan.toml", out)
    (out / "stale.txt").write_text("old")
    export(folder / "plan.toml", out, force=True)
    assert not (out / "stale.txt").exists()
    assert [p.name for p in folder.iterdir() if p.name.startswith(".")] == []


def test_round_trip_with_perfect_listeners(exported):
    _, out, _ = exported
    for folder in out.glob("P0*"):
        key = {r["trial"]: r["human"] for r in read_key(out) if r["participant"] == folder.name}
        lines = (folder / "responses.csv").read_text().splitlines()
        filled = [lines[0]] + [
            f"{line.split(',')[0]},{line.split(',')[1]},{key[line.split(',')[1]]},5,2"
            for line in lines[1:]
        ]
        (folder / "responses.csv").write_text("\n".join(filled) + "\n")
    trials = load_trials(sorted(out.glob("P0*/responses.csv")), out / "answer_key.csv")
    report = analyze(trials, runs=1000, seed=0)
    assert report["incorrect"]["mean"] == 0
    assert report["binomial"]["p"] == pytest.approx(2 * 0.5**18)


def test_json_plan_equals_toml_plan(tmp_path):
    make_recordings(tmp_path, 2)
    export(write_plan(tmp_path, wav_pairs(2), participants=4), tmp_path / "toml")
    plan = {
        "participants": 4,
        "seed": 7,
        "level": {"rule": "loudness", "target_lufs": -30},
        "pair": [
            {"id": f"p{k}", "stroke_type": kind, "human": f"h{k}.wav", "robot": f"r{k}.wav"}
            for k, kind in enumerate(("only_gravity", "low_to_high"))
        ],
    }
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    export(tmp_path / "plan.json", tmp_path / "json")
    assert read_key(tmp_path / "toml") == read_key(tmp_path / "json")


def test_stereo_recordings_beside_a_rendering_get_a_note(tmp_path):
    sf.write(tmp_path / "h0.wav", 0.1 * bounces([0.1], [1], 0, channels=2), RATE)
    (tmp_path / "hits.csv").write_text("time_s,speed_rad_s\n0.2,3.0\n")
    body = (
        '[[pair]]\nid = "x"\nstroke_type = "g"\nhuman = "h0.wav"\nrobot = { onsets = "hits.csv" }\n'
    )
    summary = export(write_plan(tmp_path, body, participants=2), tmp_path / "out")
    assert any("stereo" in n for n in summary.notes)
    audio, _ = sf.read(tmp_path / "out/P01/trial01-A.wav")
    assert audio.shape[1] == 2
