"""The build manifest checked from outside: json + hashlib on the files as they are on disk."""

import hashlib
import json
import shutil
from pathlib import Path

import pytest
import scipy.io
from cli_run import drumc

from drumc.compiler import compile_file_full
from drumc.render import load_all
from drumc.render.manifest import SHIPPED
from drumc.render.publish import write_all

SCORE = """\
orchestra "../orc/kit"
home 0rad
i 0.5s   single
i +0.3s  thud
"""
KIT = """\
include "rdp"
stick heavy     from=miniball mass=50g com=8cm
stroke thud     stick=heavy theta0=0.3rad length=3s
"""


def project(root: Path) -> Path:
    """root/scores/piece.drum playing root/orc/kit.orc, which includes the shipped rdp."""
    (root / "scores").mkdir(parents=True)
    (root / "orc").mkdir()
    (root / "orc" / "kit.orc").write_text(KIT, encoding="utf-8")
    score = root / "scores" / "piece.drum"
    score.write_text(SCORE, encoding="utf-8")
    return score


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("project")
    score = project(root)
    out = root / "out"
    result = drumc("build", "scores/piece.drum", "-o", out, "--no-audio", cwd=root)
    assert result.returncode == 0, result.stderr
    return root, score, out


def test_manifest_hashes_every_other_output_on_disk(built):
    _, _, out = built
    manifest = json.loads((out / "piece.manifest.json").read_text())
    on_disk = {p.name for p in out.iterdir()} - {"piece.manifest.json"}
    assert set(manifest["outputs"]) == on_disk and "piece.csv" in on_disk
    for name, entry in manifest["outputs"].items():
        assert entry == {"bytes": (out / name).stat().st_size, "sha256": sha(out / name)}


def test_manifest_stream_facts(built):
    root, score, out = built
    manifest = json.loads((out / "piece.manifest.json").read_text())
    stream = compile_file_full(score).stream
    c = stream.controller
    assert manifest["rate"] == c.rate == 1000
    assert manifest["samples"] == len(stream.angles)
    assert manifest["duration"] == len(stream.angles) / 1000
    assert manifest["onsets"] == len(stream.onsets)
    assert manifest["scaling"] == {
        "counts_per_rad": c.counts_per_rad,
        "zero": c.zero,
        "direction": c.direction,
        "integer": c.integer,
    }
    assert manifest["limits"] == {
        "min_angle": c.min_angle,
        "max_angle": c.max_angle,
        "max_speed": c.max_speed,
        "max_accel": c.max_accel,
    }
    assert manifest["joint"] == c.name and manifest["units"]["angle"] == "rad"
    from drumc import __version__

    assert manifest["drumc_version"] == __version__ and manifest["manifest_version"] == 1


def test_manifest_sources_are_relative_and_hashed(built):
    root, score, out = built
    sources = json.loads((out / "piece.manifest.json").read_text())["sources"]
    assert [(s["kind"], s["path"]) for s in sources] == [
        ("score", "piece.drum"),
        ("orchestra", "../orc/kit.orc"),
        ("orchestra", SHIPPED + "rdp.orc"),
    ]
    assert sources[0]["sha256"] == sha(score)
    assert sources[1]["sha256"] == sha(root / "orc" / "kit.orc")
    from drumc.resources import data_dir

    assert sources[2]["sha256"] == sha(data_dir("orchestra") / "rdp.orc")


def test_manifest_text_is_sorted_indented_and_ends_with_a_newline(built):
    _, _, out = built
    text = (out / "piece.manifest.json").read_text()
    data = json.loads(text)
    assert text == json.dumps(data, sort_keys=True, indent=2) + "\n"
    assert "/" + "tmp" not in text and str(out) not in text  # no absolute paths


def test_every_deterministic_output_is_byte_identical_elsewhere(built, tmp_path):
    root, _, out = built
    # The same project copied elsewhere, built from another folder with an absolute path.
    other = tmp_path / "elsewhere"
    shutil.copytree(root / "scores", other / "scores")
    shutil.copytree(root / "orc", other / "orc")
    again = tmp_path / "again"
    result = drumc("build", other / "scores" / "piece.drum", "-o", again, "--no-audio", cwd="/")
    assert result.returncode == 0, result.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(p.name for p in again.iterdir())
    for name in names:
        if name.endswith(".png"):
            continue  # the plot is not promised to be byte-identical
        assert (out / name).read_bytes() == (again / name).read_bytes(), name


def test_mat_source_is_the_score_file_name(built):
    _, _, out = built
    meta = scipy.io.loadmat(out / "piece.mat", simplify_cells=True)["meta"]
    assert meta["source"] == "piece.drum"
    assert (meta["min_angle"], meta["max_speed"]) == (meta["limits"][0], meta["limits"][2])


def test_manifest_is_last_and_hashes_the_staged_files(tmp_path):
    score = project(tmp_path / "p")
    compilation = compile_file_full(score)
    outputs = load_all()
    assert list(outputs)[-1] == "manifest"
    chosen = [outputs[n] for n in ("manifest", "csv", "controller")]  # order given: any
    written = write_all(
        compilation.stream, chosen, tmp_path / "o", "piece", {}, compilation.program.sources
    )
    assert [p.name for p in written][-1] == "piece.manifest.json"
    manifest = json.loads(written[-1].read_text())
    assert set(manifest["outputs"]) == {"piece.csv", "piece.controller.txt"}
    for name, entry in manifest["outputs"].items():
        assert entry["sha256"] == sha(tmp_path / "o" / name)
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == sorted(p.name for p in written)


def test_only_and_no_manifest(tmp_path):
    score = project(tmp_path / "p")
    only = drumc("build", score, "-o", tmp_path / "a", "--only", "manifest", cwd=tmp_path)
    assert only.returncode == 0, only.stderr
    (path,) = (tmp_path / "a").iterdir()
    assert path.name == "piece.manifest.json" and json.loads(path.read_text())["outputs"] == {}
    none = drumc("build", score, "-o", tmp_path / "b", "--only", "csv,onsets", cwd=tmp_path)
    assert none.returncode == 0, none.stderr  # --only lists no manifest: none is written
    assert sorted(p.name for p in (tmp_path / "b").iterdir()) == ["piece.csv", "piece.onsets.csv"]
    skip = drumc("build", score, "-o", tmp_path / "c", "--no-manifest", "--no-audio", cwd=tmp_path)
    assert skip.returncode == 0 and not list((tmp_path / "c").glob("*.manifest.json"))
    assert load_all()["manifest"].suffix == ".manifest.json"
