"""Controller text, CSV and .mat files against hand-computed commands and real readers."""

import io
import math

import numpy as np
import pytest
import scipy.io
from hypothesis import given, settings
from hypothesis import strategies as st

from drumc.controller import Controller
from drumc.errors import DrumcError
from drumc.render import controller as ctl
from drumc.render import load_all
from drumc.render.text import fixed
from drumc.stream import Marker, MotorStream, Onset

RDP = Controller(counts_per_rad=652.0, zero=2048.0, direction=-1, integer=True)


def _stream(angles, controller=RDP, onsets=(), markers=()):
    return MotorStream("piece", np.asarray(angles, dtype=float), onsets, markers, controller)


def test_integer_commands_by_hand():
    # 2048 - 652·0.1 = 1982.8; 2048 + 652·0.2623 = 2219.0196; 2048 - 652 = 1396.
    angles = [0.0, 0.1, -0.2623, 1.0]
    np.testing.assert_array_equal(ctl.commands(angles, RDP), [2048, 1983, 2219, 1396])
    buffer = io.BytesIO()
    ctl.write_controller_text(_stream(angles), buffer)
    assert buffer.getvalue() == b"2048\n1983\n2219\n1396\n"


def test_ties_round_to_even():
    up = Controller(counts_per_rad=2.0, zero=0.0)
    np.testing.assert_array_equal(ctl.commands([0.25, 0.75, -0.25], up), [0, 2, 0])


def test_float_commands_by_hand():
    c = Controller(counts_per_rad=4096 / (2 * math.pi), zero=0.0, integer=False)
    buffer = io.BytesIO()
    ctl.write_controller_text(_stream([math.pi / 2, -math.pi, 0.001], c), buffer)
    # 1024 exactly, -2048 exactly, 0.001 · 651.8986469... = 0.651899 (6 decimals)
    assert buffer.getvalue() == b"1024.0\n-2048.0\n0.651899\n"


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-1e5, 1e5, allow_nan=False), min_size=1, max_size=30),
    st.sampled_from([0, 3, 6, 9]),
)
def test_fixed_point_text_parses_back(values, decimals):
    matrix = fixed(np.array(values), decimals)
    lines = [bytes(row[row != 0]).decode() for row in matrix]
    for value, line in zip(values, lines, strict=True):
        assert float(line) == pytest.approx(value, abs=0.5 * 10**-decimals + 1e-9)
        assert ("." in line) == (decimals > 0)
        if decimals and line.split(".")[1] != "0":
            assert not line.endswith("0")


def test_csv_header_and_values():
    rate = 1000
    t = np.arange(500) / rate
    angles = 0.3 * np.sin(2 * np.pi * 2 * t)
    buffer = io.BytesIO()
    ctl.write_csv(_stream(angles), buffer)
    text = buffer.getvalue().decode("ascii")
    assert text.splitlines()[0] == (
        "time_s,angle_rad,velocity_rad_s,command,accel_rad_s2,impact,note,grip_m_s2"
    )
    data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 0], t, atol=1e-12)
    np.testing.assert_allclose(data[:, 1], angles, atol=5e-10)
    # Central differences of a 2 Hz sine: error ~ ω³h²/6 ≈ 3e-4 rad/s inside, and
    # twice that for the one-sided second-order differences at the two ends.
    w = 2 * np.pi * 2
    np.testing.assert_allclose(data[:, 2], 0.3 * w * np.cos(w * t), atol=7e-4)
    np.testing.assert_array_equal(data[:, 3], np.rint(2048 - 652 * angles))
    # Second differences: error ~ 0.3·ω⁴h²/12 inside, 0.3·ω³h ≈ 0.6 rad/s² at the two
    # ends (the one-sided second difference is the acceleration one sample further in).
    np.testing.assert_allclose(data[1:-1, 4], -0.3 * w * w * np.sin(w * t[1:-1]), atol=2e-3)
    np.testing.assert_allclose(data[[0, -1], 4], -0.3 * w * w * np.sin(w * t[[0, -1]]), atol=0.7)
    # No impacts, no markers, no grip: flags 0, note -1, grip 0.
    np.testing.assert_array_equal(data[:, 5:], np.tile([0, -1, 0], (500, 1)))


def _rich_stream():
    angles = np.linspace(-0.2623, 0.4, 1234)
    onsets = (Onset(0.0101, 4.5, 0, "single"), Onset(0.5, 2.25, 1, "gravity_f"))
    markers = (Marker(0.0, "single", "note", 0), Marker(0.4, "rest", "rest"))
    return _stream(angles, onsets=onsets, markers=markers)


def test_mat_round_trip(tmp_path):
    stream = _rich_stream()
    path = tmp_path / "piece.mat"
    ctl.write_mat(stream, path)
    m = scipy.io.loadmat(path, simplify_cells=True)
    np.testing.assert_array_equal(m["angle"], stream.angles)
    np.testing.assert_array_equal(m["time"], np.arange(1234) / 1000)
    np.testing.assert_array_equal(m["command"], ctl.commands(stream.angles, RDP))
    np.testing.assert_array_equal(m["angle_ts"]["signals"]["values"], stream.angles)
    np.testing.assert_array_equal(m["onsets"]["time"], [0.0101, 0.5])
    np.testing.assert_array_equal(m["onsets"]["speed"], [4.5, 2.25])
    assert list(m["onsets"]["stroke"]) == ["single", "gravity_f"]
    assert list(m["markers"]["kind"]) == ["note", "rest"]
    meta = m["meta"]
    assert (meta["rate"], meta["counts_per_rad"], meta["zero"], meta["direction"]) == (
        1000,
        652,
        2048,
        -1,
    )
    assert list(meta["strokes"]) == ["gravity_f", "single"] and meta["name"] == "piece"


def test_outputs_are_byte_identical(tmp_path, monkeypatch):
    stream = _rich_stream()
    first, second = tmp_path / "a.mat", tmp_path / "b.mat"
    monkeypatch.setattr("time.asctime", lambda *a: "Mon Jan  1 00:00:00 2024")
    ctl.write_mat(stream, first)
    monkeypatch.setattr("time.asctime", lambda *a: "Tue Jan  2 11:11:11 2024")
    ctl.write_mat(stream, second)
    assert first.read_bytes() == second.read_bytes()
    assert first.read_bytes().startswith(b"MATLAB 5.0 MAT-file, written by drumc")
    for write in (ctl.write_csv, ctl.write_controller_text):
        a, b = io.BytesIO(), io.BytesIO()
        write(stream, a)
        write(stream, b)
        assert a.getvalue() == b.getvalue()


def test_failed_write_keeps_previous_file(tmp_path):
    path = tmp_path / "piece.controller.txt"
    ctl.write_controller_text(_stream([0.0, 0.1]), path)
    with pytest.raises(DrumcError, match="non-finite angle at sample 1"):
        ctl.write_controller_text(_stream([0.0, np.nan]), path)
    assert path.read_text() == "2048\n1983\n"
    assert [p.name for p in tmp_path.iterdir()] == ["piece.controller.txt"]


def test_registered_renderers_write_their_files(tmp_path):
    renderers = load_all()
    stream = _rich_stream()
    for name, suffix in (("controller", ".controller.txt"), ("csv", ".csv"), ("mat", ".mat")):
        assert renderers[name].suffix == suffix
        path = tmp_path / f"piece{suffix}"
        renderers[name].write(stream, path, {})
        assert path.stat().st_size > 0
    assert len((tmp_path / "piece.controller.txt").read_text().splitlines()) == 1234


def test_mat_has_the_channels_and_the_limits(tmp_path):
    stream = _rich_stream()
    path = tmp_path / "piece.mat"
    ctl.write_mat(stream, path)
    m = scipy.io.loadmat(path, simplify_cells=True)
    # Onsets at 10.1 ms and 0.5 s flag samples 11 and 500; note 0 owns 0..399, the rest -1.
    assert np.flatnonzero(m["impact"]).tolist() == [11, 500]
    assert m["note"].tolist() == [0.0] * 400 + [-1.0] * 834
    np.testing.assert_array_equal(m["grip"], np.zeros(1234))
    # A straight line: every difference, one-sided or central, is its slope; accel 0.
    slope = (0.4 + 0.2623) / 1233 * 1000
    np.testing.assert_allclose(m["velocity"], slope, rtol=1e-9)
    np.testing.assert_allclose(m["accel"], 0.0, atol=1e-6)
    for name in ("angle", "velocity", "accel", "command", "impact", "note", "grip"):
        ts = m[f"{name}_ts"]
        np.testing.assert_array_equal(ts["time"], m["time"])
        np.testing.assert_array_equal(ts["signals"]["values"], m[name])
        assert ts["signals"]["dimensions"] == 1
    meta = m["meta"]
    c = stream.controller
    assert [meta[k] for k in ("min_angle", "max_angle", "max_speed", "max_accel")] == [
        c.min_angle,
        c.max_angle,
        c.max_speed,
        c.max_accel,
    ]
    assert meta["samples"] == 1234 and len(meta["source"]) == 0  # no score file: empty


def test_mat_source_is_a_file_name():
    assert ctl.source_name("scores/alive.drum") == "alive.drum"
    assert ctl.source_name("/abs/path/piece.drum") == "piece.drum"
    assert ctl.source_name("<score>") == "" and ctl.source_name(None) == ""
