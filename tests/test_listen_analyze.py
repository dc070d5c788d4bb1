"""Reading answer sheets and the analysis report."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drumc.errors import DrumcError
from drumc.listen.analyze import analyze
from drumc.listen.report import format_report
from drumc.listen.responses import load_trials

DATA = Path(__file__).parent / "data" / "listen"
KEY = DATA / "thesis_key.csv"
RESPONSES = DATA / "thesis_responses.csv"


@pytest.fixture(scope="module")
def thesis_report():
    return analyze(load_trials([RESPONSES], KEY), runs=50_000, seed=0)


def test_reconstruction_reproduces_the_thesis_summaries(thesis_report):
    r = thesis_report
    assert len(r["participants"]) == 22 and r["trials"] == 220
    assert r["incorrect"]["mean"] == pytest.approx(4.227, abs=5e-4)
    assert r["incorrect"]["sd"] == pytest.approx(2.6535, abs=5e-5)
    assert r["by_stroke_type"]["only_gravity"]["proportion_incorrect"] == pytest.approx(
        0.4318, abs=5e-5
    )
    assert r["by_stroke_type"]["low_to_high"]["proportion_incorrect"] == pytest.approx(
        0.4091, abs=5e-5
    )
    assert r["similarity"]["trials"]["mean"] == pytest.approx(3.2409, abs=5e-5)


def test_thesis_welch_from_the_reconstruction(thesis_report):
    w = thesis_report["welch"]
    assert w["n1"] == w["n2"] == 22 and w["runs"] == 50_000
    # Our simulated population differs from the thesis's by Monte-Carlo error only.
    assert w["t"] == pytest.approx(-1.1774, abs=0.01)
    assert w["p"] == pytest.approx(0.2474, abs=0.01)


def test_sound_tests_on_the_reconstruction(thesis_report):
    r = thesis_report
    assert r["binomial"]["correct"] == 127
    assert r["binomial"]["p"] < 0.05  # pooled trials: better than chance
    assert r["listener_t_test"]["p"] > 0.05  # per listener: not significant
    assert not r["equivalence"]["equivalent"]
    assert r["trials_needed"]["trials"] == 214


def test_point_biserial_equals_pearson_on_the_trials(thesis_report):
    trials = load_trials([RESPONSES], KEY)
    r = np.corrcoef(trials.correct.astype(float), trials.confidence)[0, 1]
    assert thesis_report["confidence_vs_correct"]["r"] == pytest.approx(r, abs=1e-12)


def test_incorrect_counts_by_hand(tmp_path):
    key = _write(
        tmp_path / "key.csv",
        "participant,trial,human,stroke_type,pair\n"
        "a,1,A,g,p1\na,2,B,l,p2\nb,1,B,g,p1\nb,2,A,l,p2\n",
    )
    resp = _write(
        tmp_path / "r.csv",
        "participant,trial,answer,confidence,similarity,note\n"
        "a,1,A,5,4,x\na,2,A,2,3,\nb,1,a,4,1,\nb,2,A,3,2,\n",
    )
    r = analyze(load_trials([resp], key), runs=200, seed=0)
    assert [p["incorrect"] for p in r["participants"]] == [1, 1]
    assert r["by_stroke_type"]["g"]["incorrect"] == 1
    assert r["by_stroke_type"]["l"]["incorrect"] == 1
    assert r["similarity"]["trials"]["mean"] == pytest.approx(2.5)
    assert "not evidence" in format_report(r)


def test_responses_may_be_split_over_files(tmp_path):
    rows = RESPONSES.read_text().splitlines()
    one = _write(tmp_path / "one.csv", "\n".join(rows[:100]) + "\n")
    two = _write(tmp_path / "two.csv", "\n".join([rows[0], *rows[100:]]) + "\n")
    split = load_trials([one, two], KEY)
    whole = load_trials([RESPONSES], KEY)
    assert np.array_equal(split.correct, whole.correct)


def _errors_of(
    responses: str, tmp_path, key="participant,trial,human,stroke_type\na,1,A,g\na,2,B,g\n"
) -> str:
    k = _write(tmp_path / "key.csv", key)
    r = _write(tmp_path / "resp.csv", responses)
    with pytest.raises(DrumcError) as info:
        load_trials([r], k)
    return info.value.format()


def test_unknown_trial_names_file_and_line(tmp_path):
    text = _errors_of(
        "participant,trial,answer,confidence,similarity\na,1,A,3,3\na,2,B,3,3\na,3,A,3,3\n",
        tmp_path,
    )
    assert "resp.csv:4:3: error: participant 'a' trial 3 is not in the answer key" in text


def test_missing_answer_and_bad_values(tmp_path):
    text = _errors_of(
        "participant,trial,answer,confidence,similarity\na,1,,3,3\na,2,C,7,x\n", tmp_path
    )
    assert "resp.csv:2:5: error: answer: missing" in text
    assert "resp.csv:3:5: error: answer: 'C' is not A or B" in text
    assert "resp.csv:3:7: error: confidence: '7'" in text
    assert "resp.csv:3:9: error: similarity: 'x'" in text
    assert "key.csv:2:1: error: no response for participant 'a' trial 1" in text


def test_duplicates_and_bad_header(tmp_path):
    text = _errors_of(
        "participant,trial,answer,confidence,similarity\na,1,A,3,3\na,1,B,3,3\na,2,A,1,1\n",
        tmp_path,
    )
    assert "resp.csv:3:3: error: second response for participant 'a' trial 1" in text
    text = _errors_of("participant,trial,answer\na,1,A\n", tmp_path)
    assert "resp.csv:1:1: error: header lacks column(s) confidence, similarity" in text
    text = _errors_of(
        "participant,trial,answer,confidence,similarity\na,1,A,3,3\n",
        tmp_path,
        key="participant,trial,human,stroke_type\na,1,A,g\na,1,B,g\na,2,X,g\n",
    )
    assert "key.csv:3:3: error: duplicate key entry" in text
    assert "key.csv:4:5: error: human: 'X' is not A or B" in text


def test_missing_file_is_a_drumc_error(tmp_path):
    with pytest.raises(DrumcError, match="file not found"):
        load_trials([tmp_path / "nope.csv"], KEY)


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_conclusion_in_plain_words(thesis_report):
    text = thesis_report["conclusion"]
    assert "no significant difference from guessing" in text
    assert "not evidence that listeners cannot tell the two apart" in text
    assert "better than chance" in text  # pooled binomial, p = 0.026
    assert "listener-level t-test" in text  # the two chance tests disagree
    assert "indistinguishability is not established" in text


def test_listener_level_confidence_correlation_by_hand(thesis_report):
    people = thesis_report["participants"]
    wrong = np.array([p["incorrect"] for p in people], float)
    conf = np.array([p["mean_confidence"] for p in people])
    r = np.corrcoef(wrong, conf)[0, 1]
    assert thesis_report["listener_confidence_vs_incorrect"]["r"] == pytest.approx(r, abs=1e-12)
