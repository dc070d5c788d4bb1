"""The block-wise .mat writer against scipy.io.savemat of the same variables as whole arrays.

The reference is the dictionary earlier versions handed to savemat, built
here from the whole-stream channels (``channels``), so every byte of the
block-wise file — tags, sizes, padding, struct layout, the small variables
savemat appends — is checked against scipy's own writer.
"""

import io

import numpy as np
import pytest
import scipy.io

from drumc import __version__
from drumc.controller import Controller
from drumc.render import controller as ctl
from drumc.render import matfile
from drumc.render.channels import channels
from drumc.stream import Marker, MotorStream, Onset

RDP = Controller(counts_per_rad=652.0, zero=2048.0, direction=-1, integer=True)


def _column(values):
    return np.asarray(values, dtype=float).reshape(-1, 1)


def _cells(strings):
    cells = np.empty((len(strings), 1), dtype=object)
    for i, s in enumerate(strings):
        cells[i, 0] = s
    return cells


def _reference(stream: MotorStream, loops: dict) -> bytes:
    """What ``savemat`` writes of the whole-array variables (the pre-block writer)."""
    c, ch, onsets = stream.controller, channels(stream), stream.onsets
    time = _column(ch.time)
    signals = {
        "angle": _column(ch.angle),
        "velocity": _column(ch.velocity),
        "accel": _column(ch.accel),
        "command": _column(ctl.commands(ch.written, c, stream.envelope)),
        "impact": _column(ch.impact),
        "note": _column(ch.note),
        "grip": _column(ch.grip),
    }

    def ts(values):
        return {"time": time, "signals": {"values": values, "dimensions": 1}}

    variables = {"time": time, **signals, **{f"{k}_ts": ts(v) for k, v in signals.items()}}
    variables["onsets"] = {
        "time": _column([o.time for o in onsets]),
        "speed": _column([o.speed for o in onsets]),
        "note": _column([o.note for o in onsets]),
        "stroke": _cells([o.stroke for o in onsets]),
    }
    variables["markers"] = {
        "time": _column([m.time for m in stream.markers]),
        "label": _cells([m.label for m in stream.markers]),
        "kind": _cells([m.kind for m in stream.markers]),
    }
    limits = [c.min_angle, c.max_angle, c.max_speed, c.max_accel]
    variables["meta"] = {
        "name": stream.name,
        "source": "",
        "controller": c.name,
        "rate": float(c.rate),
        "counts_per_rad": float(c.counts_per_rad),
        "zero": float(c.zero),
        "direction": float(c.direction),
        "integer": float(c.integer),
        "limits": np.array([limits]),
        "min_angle": float(c.min_angle),
        "max_angle": float(c.max_angle),
        "max_speed": float(c.max_speed),
        "max_accel": float(c.max_accel),
        "samples": float(len(ch.angle)),
        "duration": float(stream.duration),
        "strokes": _cells(sorted({o.stroke for o in onsets})),
        "drumc_version": __version__,
    }
    for name, values in loops.items():
        variables[name] = _column(values)
        variables[f"{name}_ts"] = ts(_column(values))
    buffer = io.BytesIO()
    scipy.io.savemat(buffer, variables, oned_as="column", do_compression=False)
    return ctl.MAT_HEADER.ljust(116) + buffer.getvalue()[116:]


def _stream(n: int, seed: int = 3) -> MotorStream:
    rng = np.random.default_rng(seed)
    angles = np.clip(np.cumsum(rng.normal(0, 0.002, n)), RDP.min_angle, 0.9)
    grip = np.where(np.arange(n) % 700 < 300, 150.0, 0.0)
    times = np.sort(rng.uniform(0, n / 1000, max(1, n // 900)))
    strokes = ("single", "gravity_f", "double")
    onsets = [Onset(float(t), 3.0 + i % 5, i, strokes[i % 3]) for i, t in enumerate(times)]
    markers = [
        Marker(round(float(t) - 0.02, 3), strokes[i % 3], "note", i) for i, t in enumerate(times)
    ] + [Marker(0.0, "rest", "rest")]
    return MotorStream("piece", angles, onsets, markers, RDP, grip=grip)


@pytest.mark.parametrize("n", [1, 2, 1234, 2 * ctl.CHUNK_LINES + 999])
def test_block_wise_file_is_byte_for_byte_savemat(tmp_path, n):
    stream = _stream(n)
    path = tmp_path / "piece.mat"
    ctl.write_mat(stream, path)
    assert path.read_bytes() == _reference(stream, {})


def test_loop_channels_as_arrays_or_window_functions_match_savemat(tmp_path):
    stream = _stream(ctl.CHUNK_LINES + 4321)
    n = len(stream)
    torque = np.sin(np.arange(n) / 300.0)
    gains = np.column_stack([np.full(n, 8.0), np.arange(n) % 7 * 1.5, np.full(n, 0.15)])
    loops = {"torque_nm": torque, "kp": gains[:, 0], "ki": gains[:, 1], "kd": gains[:, 2]}
    want = _reference(stream, loops)
    for torque_channel in (torque, lambda lo, hi: torque[lo:hi]):
        path = tmp_path / "piece.mat"
        ctl.write_mat(stream, path, {"torque": torque_channel, "gains": gains})
        assert path.read_bytes() == want
    m = scipy.io.loadmat(path, simplify_cells=True)
    np.testing.assert_array_equal(m["ki_ts"]["signals"]["values"], gains[:, 1])
    np.testing.assert_array_equal(m["torque_nm"], torque)


def test_small_elements_pack_into_their_tag():
    # MATLAB's small data element: byte count in the tag's upper half, data in its last 4 bytes.
    assert matfile.element(matfile.MI_INT8, b"time") == b"\x01\x00\x04\x00time"
    assert matfile.element(matfile.MI_INT8, b"") == b"\x01\x00\x00\x00\x00\x00\x00\x00"
    # Otherwise a full tag, the data, and zero padding to 8 bytes.
    assert matfile.element(matfile.MI_INT8, b"angle") == (
        b"\x01\x00\x00\x00\x05\x00\x00\x00angle\x00\x00\x00"
    )


@pytest.mark.parametrize(
    "value",
    [
        "",
        "a",
        "snare",
        "é ♩ drumc",  # dimensions count characters, the data is their UTF-8
        2.5,
        7,
        np.array([[0.1, -0.2, 3.0, 4e300]]),
        np.zeros((0, 1)),
        _cells([]),
        _cells(["", "x", "ghost", "flam ♩"]),
        {"a": 1.0, "long_field": "text", "inner": {"cells": _cells(["p", "q"]), "n": 3}},
    ],
    ids=repr,
)
def test_small_variables_are_laid_out_as_savemat_writes_them(value):
    # Each small variable alone, after the file header, against savemat's bytes.
    ours, theirs = io.BytesIO(), io.BytesIO()
    matfile.write_v5(ours, b"text", [("variable", value)], [])
    scipy.io.savemat(theirs, {"variable": value}, oned_as="column", do_compression=False)
    assert ours.getvalue()[128:] == theirs.getvalue()[128:]
