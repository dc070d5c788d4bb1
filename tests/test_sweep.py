"""`drumc sweep`: the grid format, the results table against the engine, reruns from the
cache, parallel runs, and failures that leave the output folder as it was."""

import csv

import numpy as np
import pytest
import soundfile as sf
from cli_run import drumc

from drumc import frontend
from drumc.cli import main
from drumc.errors import DrumcError
from drumc.physics import engine
from drumc.physics.profiles import Constant
from drumc.physics.spec import BounceStroke
from drumc.physics.stick import SNARE, Drum
from drumc.sweep.grid import load_grid
from drumc.sweep.run import STATS, impact_stats

GRID = """\
[stroke]
theta0 = 0.1
length = 1500

[grid]
theta0 = {start = 0.0, stop = 0.4, num = 3}
restitution = [0.7, 0.85]
grip = [0, 80]

[render]
stream = true
audio = true
rate = 22050
"""


def _write(tmp_path, text, name="grid.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _rows(folder):
    with open(folder / "results.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def test_results_agree_with_the_engine_point_by_point(tmp_path):
    assert main(["sweep", str(_write(tmp_path, GRID)), "-o", str(tmp_path / "out")]) == 0
    rows = _rows(tmp_path / "out")
    assert len(rows) == 12
    assert list(rows[0]) == ["point", "theta0", "restitution", "grip", *STATS, "key"]
    for row in rows:
        spec = BounceStroke(
            theta0=float(row["theta0"]),
            drum=Drum(SNARE.height, float(row["restitution"])),
            grip=Constant(float(row["grip"])),
            length_samples=1500,
        )
        direct = engine.simulate(spec)
        assert int(row["impact_count"]) == len(direct.impact_times)
        assert float(row["first_speed"]) == direct.impact_speeds[0]
        d = np.diff(direct.impact_times)
        assert float(row["interval_mean_s"]) == pytest.approx(d.mean(), rel=1e-12)
        assert float(row["interval_max_s"]) == d.max()
        angles = np.loadtxt(tmp_path / "out" / f"point-{int(row['point']):05d}.angles.txt")
        assert np.array_equal(angles, direct.angles)
    audio, rate = sf.read(tmp_path / "out" / "point-00000.wav")
    assert rate == 22050 and np.abs(audio).max() > 0.01


def test_the_grid_runs_in_product_order(tmp_path):
    points = list(load_grid(_write(tmp_path, GRID)).points())
    assert points[0] == {"theta0": 0.0, "restitution": 0.7, "grip": 0}
    assert points[1] == {"theta0": 0.0, "restitution": 0.7, "grip": 80}
    assert points[-1] == {"theta0": 0.4, "restitution": 0.85, "grip": 80}


def test_a_rerun_is_bit_identical_and_reads_the_cache(tmp_path, monkeypatch):
    grid = _write(tmp_path, GRID)
    out = tmp_path / "out"
    assert main(["sweep", str(grid), "-o", str(out)]) == 0
    first = (out / "results.csv").read_bytes()
    wav = (out / "point-00003.wav").read_bytes()

    def no_engine(spec):
        raise AssertionError("the rerun simulated a stroke instead of reading the cache")

    monkeypatch.setattr(engine, "simulate", no_engine)
    assert main(["sweep", str(grid), "-o", str(out)]) == 0
    assert (out / "results.csv").read_bytes() == first
    assert (out / "point-00003.wav").read_bytes() == wav
    # Into a fresh folder: the physics still comes from the cache, the files are the same.
    assert main(["sweep", str(grid), "-o", str(tmp_path / "again")]) == 0
    assert (tmp_path / "again" / "results.csv").read_bytes() == first
    assert (tmp_path / "again" / "point-00003.wav").read_bytes() == wav


def test_two_jobs_give_the_same_results_as_one(tmp_path):
    grid = _write(tmp_path, GRID.replace("audio = true", "audio = false"))
    done = drumc("sweep", str(grid), "-j", "2", "-o", str(tmp_path / "two"))
    assert done.returncode == 0, done.stderr
    assert "12 points" in done.stdout
    assert main(["sweep", str(grid), "-o", str(tmp_path / "one")]) == 0
    assert (tmp_path / "two" / "results.csv").read_bytes() == (
        tmp_path / "one" / "results.csv"
    ).read_bytes()


def test_a_random_sample_is_reproducible_and_inside_the_ranges(tmp_path):
    text = (
        "[grid]\ntheta0 = {start=0.0, stop=0.3, num=2}\nrestitution = [0.6, 0.9]\n"
        "[sample]\nn = 7\nseed = 3\n[stroke]\nlength = 800\n"
    )
    points = list(load_grid(_write(tmp_path, text)).points())
    assert len(points) == 7 and points == list(load_grid(_write(tmp_path, text)).points())
    assert all(0.0 <= p["theta0"] <= 0.3 and p["restitution"] in (0.6, 0.9) for p in points)
    assert len({p["theta0"] for p in points}) == 7  # drawn, not the grid's two values


@pytest.mark.parametrize(
    "text, message",
    [
        ("[grid]\nthetta0 = [0.1, 0.2]\n", "2:1: error: unknown parameter 'thetta0'"),
        ("[grid]\ntheta0 = {start=0, stop=1, num=0}\n", "an empty range"),
        ("[grid]\ntheta0 = []\n", "is an empty list"),
        ("[grid]\ntheta0 = {start=0, stop=1}\n", "missing num"),
        ("[rendr]\naudio = true\n", "unknown table [rendr]"),
        ('[stroke]\nfrom = "gravity_ff"\n', "unknown stroke 'gravity_ff'"),
        ("[grid]\ntheta0 = [-0.5, 0.2]\n", "below the drumhead"),
        ("[render]\naudio = 1\n", "must be true or false"),
        ("[grid\n", "not valid TOML"),
    ],
)
def test_bad_grids_are_one_error_exit_2_and_write_nothing(tmp_path, text, message):
    grid = _write(tmp_path, text)
    done = drumc("sweep", str(grid), "-o", str(tmp_path / "out"))
    assert done.returncode == 2, done.stderr
    assert message in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists()


def test_a_typo_suggests_the_parameter(tmp_path):
    with pytest.raises(DrumcError) as caught:
        load_grid(_write(tmp_path, "[stroke]\nrestitutoin = 0.8\n"))
    assert caught.value.hint == "did you mean 'restitution'?"


def test_a_failing_point_leaves_the_output_folder_as_it_was(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").write_text("earlier\n")
    # The middle value fails in the engine (a restore longer than the stroke); the
    # corners, checked up front, are fine.
    grid = _write(
        tmp_path,
        "[stroke]\nlength = 1000\n[render]\nstream = true\n"
        "[grid]\nrestore_duration = [0.3, 5.0, 0.4]\n",
    )
    done = drumc("sweep", str(grid), "-o", str(out))
    assert done.returncode == 2 and "restore duration" in done.stderr, done.stderr
    assert sorted(p.name for p in out.iterdir()) == ["results.csv"]
    assert (out / "results.csv").read_text() == "earlier\n"


def test_a_missing_backend_extra_is_one_line(tmp_path):
    pytest.importorskip("joblib")
    grid = _write(tmp_path, GRID)
    for backend in ("dask", "ray"):
        try:
            __import__(backend)
            continue
        except ImportError:
            pass
        done = drumc("sweep", str(grid), "--backend", backend, "-o", str(tmp_path / "x"))
        assert done.returncode == 2
        assert done.stderr == (
            f"error: --backend {backend} needs the '{backend}' extra: "
            f"pip install 'drumc[{backend}]'\n"
        )


def test_impact_stats_of_a_stroke_without_bounces_are_empty_cells():
    stats = impact_stats(np.empty(0), np.empty(0))
    assert stats["impact_count"] == 0 and np.isnan(stats["interval_mean_s"])


def test_library_strokes_can_be_the_base(tmp_path):
    grid = load_grid(_write(tmp_path, '[stroke]\nfrom = "l2h_mf"\n[grid]\nomega0 = [0, 1]\n'))
    spec = grid.spec({"omega0": 1.0})
    assert spec.grip == frontend.stroke("l2h_mf").grip and spec.omega0 == 1.0
