"""The closed-loop channels of the build outputs, and the plant an orchestra names.

The CSV and .mat carry the feedforward torque when a plant is known (the
controller's ``plant=``, or ``drumc build --plant``) and the per-note gain
schedule with ``--gains``; both must equal what the preview package computes.
"""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from drumc.cli import main
from drumc.compiler import compile_file_full
from drumc.errors import DrumcError
from drumc.frontend import load_orchestra
from drumc.preview.feedforward import feedforward_torque
from drumc.preview.plant import default_plant_path, load_plant
from drumc.preview.schedule import gain_schedule, load_gains
from drumc.resources import data_dir

SCORE = "i 0.5s single\ni 1.5s gravity_mf stretch=0.5\ni 5s single reverse\n"


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    return {key: np.array([float(r[key]) for r in rows]) for key in rows[0]}


def test_the_shipped_orchestra_names_the_shipped_plant():
    controller = load_orchestra(data_dir("orchestra") / "rdp.orc").controller()
    assert Path(controller.plant) == default_plant_path().resolve()


def test_build_writes_the_feedforward_torque_of_the_orchestras_plant(tmp_path):
    (tmp_path / "piece.drum").write_text(SCORE)
    assert (
        main(["build", str(tmp_path / "piece.drum"), "-o", str(tmp_path), "--only", "csv,mat"]) == 0
    )
    compilation = compile_file_full(tmp_path / "piece.drum")
    want = feedforward_torque(compilation.stream, load_plant(default_plant_path()))
    got = read_csv(tmp_path / "piece.csv")
    np.testing.assert_allclose(got["torque_nm"], want, atol=5e-10)
    assert "kp" not in got  # no schedule without --gains
    mat = scipy.io.loadmat(tmp_path / "piece.mat")
    np.testing.assert_array_equal(mat["torque_nm"].ravel(), want)


def test_build_writes_the_gain_schedule_of_a_tuned_table(tmp_path):
    (tmp_path / "piece.drum").write_text(SCORE)
    table = tmp_path / "gains.toml"
    table.write_text(
        "format = 1\n[default]\nkp_nm_per_rad = 8\nki_nm_per_rad_s = 40\nkd_nm_s_per_rad = 0.15\n"
        "[stroke.single]\nkp_nm_per_rad = 12\nki_nm_per_rad_s = 50\nkd_nm_s_per_rad = 0.2\n"
    )
    args = ["build", str(tmp_path / "piece.drum"), "-o", str(tmp_path), "--only", "csv"]
    assert main([*args, "--gains", str(table)]) == 0
    got = read_csv(tmp_path / "piece.csv")
    stream = compile_file_full(tmp_path / "piece.drum").stream
    want = gain_schedule(stream, load_gains(table))
    np.testing.assert_allclose(np.column_stack([got["kp"], got["ki"], got["kd"]]), want)
    single = got["note"] == 0
    assert np.all(got["kp"][single] == 12) and np.all(got["kp"][got["note"] == 1] == 8)


def test_an_orchestra_names_its_own_plant_and_the_preview_uses_it(tmp_path):
    weak = (
        default_plant_path()
        .read_text()
        .replace("torque_limit_nm = 0.19", "torque_limit_nm = 0.002")
    )
    assert weak != default_plant_path().read_text()
    (tmp_path / "weak.plant.toml").write_text(weak)
    shutil.copy(data_dir("orchestra") / "rdp.orc", tmp_path / "arm.orc")
    text = (tmp_path / "arm.orc").read_text().replace("rdp.plant.toml", "weak.plant.toml")
    (tmp_path / "arm.orc").write_text(text)
    (tmp_path / "piece.drum").write_text('orchestra "arm.orc"\n' + SCORE)
    compilation = compile_file_full(tmp_path / "piece.drum")
    assert Path(compilation.stream.controller.plant) == (tmp_path / "weak.plant.toml").resolve()
    assert main(["preview", str(tmp_path / "piece.drum"), "--strict"]) == 2  # it misses


def test_a_plant_that_is_not_there_is_an_error_at_its_line(tmp_path):
    (tmp_path / "arm.orc").write_text('include "rdp.orc"\ncontroller arm plant="nowhere.toml"\n')
    (tmp_path / "piece.drum").write_text('orchestra "arm.orc"\ncontroller arm\ni 0.5s single\n')
    with pytest.raises(DrumcError) as caught:
        compile_file_full(tmp_path / "piece.drum")
    assert "cannot find the plant file 'nowhere.toml'" in str(caught.value)
    assert "arm.orc:2:" in caught.value.format() or "arm.orc:2:" in str(caught.value.errors[0])


def test_a_misspelt_table_in_a_gain_file_is_an_error(tmp_path):
    table = tmp_path / "gains.toml"
    text = (
        "format = 1\n[default]\nkp_nm_per_rad = 8\nki_nm_per_rad_s = 40\nkd_nm_s_per_rad = 0.15\n"
    )
    table.write_text(text + "[strokes.single]\nkp_nm_per_rad = 12\n")
    with pytest.raises(DrumcError, match="no 'strokes'"):
        load_gains(table)


def _windows(n: int, size: int, seed: int):
    """Consecutive windows of ``size`` ticks, and random ones (any start, any length)."""
    rng = np.random.default_rng(seed)
    yield from ((lo, min(lo + size, n)) for lo in range(0, n, size))
    for _ in range(40):
        lo = int(rng.integers(0, n))
        yield lo, int(rng.integers(lo, n + 1))


@pytest.mark.parametrize(
    "impacts",
    [
        # A chatter of impacts masking a long run of ticks across window edges,
        # impacts on the first and last ticks, none at all.
        np.concatenate([[0.0, 0.0004], np.arange(0.995, 1.031, 0.0015), [1.9995, 2.4]]),
        np.array([]),
        np.arange(0, 2.5, 0.0009),  # every tick masked: no α to bridge from
    ],
)
def test_torque_of_any_window_is_that_slice_of_the_whole_stream(impacts):
    from drumc.controller import Controller
    from drumc.preview.feedforward import TorqueWindows
    from drumc.stream import MotorStream, Onset

    rng = np.random.default_rng(1)
    n = 2500
    angles = np.cumsum(rng.normal(0, 0.003, n))
    onsets = [Onset(float(t), 3.0, i, "single") for i, t in enumerate(impacts)]
    stream = MotorStream("piece", angles, onsets, (), Controller())
    plant = load_plant(default_plant_path())
    whole = feedforward_torque(stream, plant)
    windows = TorqueWindows(stream, plant)
    for lo, hi in _windows(n, 64, 2):
        np.testing.assert_array_equal(windows(lo, hi), whole[lo:hi], err_msg=f"{lo}..{hi}")


def test_gains_of_any_window_are_that_slice_of_the_whole_schedule(tmp_path):
    from drumc.preview.schedule import GainWindows

    (tmp_path / "piece.drum").write_text(SCORE + "rest + 1s\ni 7.5s single\n")
    table = tmp_path / "gains.toml"
    table.write_text(
        "format = 1\n[default]\nkp_nm_per_rad = 8\nki_nm_per_rad_s = 40\nkd_nm_s_per_rad = 0.15\n"
        "[stroke.single]\nkp_nm_per_rad = 12\nki_nm_per_rad_s = 50\nkd_nm_s_per_rad = 0.2\n"
    )
    stream = compile_file_full(tmp_path / "piece.drum").stream
    whole = gain_schedule(stream, load_gains(table))
    assert len(np.unique(whole, axis=0)) == 2  # both rows of the table are in use
    windows = GainWindows(stream, load_gains(table))
    for lo, hi in _windows(len(stream), 1000, 3):
        np.testing.assert_array_equal(windows(lo, hi), whole[lo:hi])
