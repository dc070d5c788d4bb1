"""Controller files: the stream as the arm's host computer loads it.

The thesis's "output scaling module" turns each angle into a motor command,

    command = zero + direction · angle · counts_per_rad

rounded to the nearest integer (ties to even) when the controller block says
``integer``.  Three files carry it:

- ``NAME.controller.txt``: one command per line, one line per control tick;
- ``NAME.csv``: ``time_s,angle_rad,velocity_rad_s,command`` per tick;
- ``NAME.mat``: MATLAB v5 file with the signals, the onsets, the markers and
  the scaling, ready for ``load`` or a Simulink From Workspace block.

Numbers are written in fixed precision (trailing zeros dropped) by array
operations, so the same stream gives byte-identical files, quickly.
"""

from __future__ import annotations

import os
from contextlib import nullcontext

import numpy as np

from .. import __version__
from ..errors import DrumcError
from ..outputs import atomic_path, atomic_write
from ..stream import Controller, MotorStream
from . import register

CSV_HEADER = "time_s,angle_rad,velocity_rad_s,command"
CHUNK_LINES = 1 << 16  # lines formatted at a time: bounds memory for long streams
# Fraction digits written: far below the encoder's resolution and the solver's error.
TIME_DECIMALS = 6  # s: exact for any rate that divides 1 MHz
ANGLE_DECIMALS = 9  # rad
VELOCITY_DECIMALS = 6  # rad/s
COMMAND_DECIMALS = 6  # counts, when the controller takes float commands
MAT_HEADER = f"MATLAB 5.0 MAT-file, written by drumc {__version__}".encode("ascii")


def commands(angles: np.ndarray, controller: Controller) -> np.ndarray:
    """Motor commands for angles (n,) rad: int64 (n,) if ``controller.integer``, else float64."""
    scaled = controller.zero + controller.direction * controller.counts_per_rad * np.asarray(
        angles, dtype=float
    )
    return np.rint(scaled).astype(np.int64) if controller.integer else scaled


def velocity(angles: np.ndarray, rate: int) -> np.ndarray:
    """Angular velocity (n,) rad/s by central differences (one-sided at both ends)."""
    angles = np.asarray(angles, dtype=float)
    if len(angles) < 2:
        return np.zeros_like(angles)
    return np.gradient(angles, 1.0 / rate)


def _fixed(values: np.ndarray, decimals: int) -> np.ndarray:
    """Decimal text of (m,) values as an (m, w) uint8 matrix, right-aligned, NUL-padded.

    Rounded to ``decimals`` fraction digits; trailing fraction zeros are dropped
    but one is kept ("2.0"), and ``decimals=0`` gives integers.  NUL bytes are
    removed when rows are joined, so each field takes only its own width.
    """
    scale = 10**decimals
    q = np.rint(np.asarray(values, dtype=float) * scale).astype(np.int64)
    whole, frac = np.divmod(np.abs(q), scale)
    width = len(str(int(whole.max()))) if len(q) else 1
    powers = 10 ** np.arange(width - 1, -1, -1, dtype=np.int64)
    leading = (whole[:, None] < powers) & (powers > 1)
    parts = [
        np.where(q < 0, ord("-"), 0)[:, None],
        np.where(leading, 0, 48 + whole[:, None] // powers % 10),
    ]
    if decimals:
        fpowers = 10 ** np.arange(decimals - 1, -1, -1, dtype=np.int64)
        trailing = frac[:, None] % (10 * fpowers) == 0
        trailing[:, 0] = False
        parts.append(np.full((len(q), 1), ord(".")))
        parts.append(np.where(trailing, 0, 48 + frac[:, None] // fpowers % 10))
    return np.hstack(parts).astype(np.uint8)


def _rows(columns: list[np.ndarray], decimals: list[int]) -> bytes:
    """CSV rows of equal-length columns, fields joined by commas, lines ended by newlines."""
    n = len(columns[0])
    fields = []
    for column, d in zip(columns, decimals, strict=True):
        fields += [_fixed(column, d), np.full((n, 1), ord(","), dtype=np.uint8)]
    fields[-1] = np.full((n, 1), ord("\n"), dtype=np.uint8)
    matrix = np.hstack(fields)
    return matrix[matrix != 0].tobytes()


def _command_decimals(controller: Controller) -> int:
    return 0 if controller.integer else COMMAND_DECIMALS


def _open_binary(target):
    if isinstance(target, (str, os.PathLike)):
        return atomic_write(target, "wb")
    return nullcontext(target)


def _check_finite(stream: MotorStream) -> np.ndarray:
    angles = np.asarray(stream.angles, dtype=float)
    if not np.all(np.isfinite(angles)):
        bad = int(np.flatnonzero(~np.isfinite(angles))[0])
        raise DrumcError(f"stream {stream.name!r} has a non-finite angle at sample {bad}")
    return angles


def write_controller_text(stream: MotorStream, target) -> None:
    """``NAME.controller.txt``: one command per line (to a path, atomically, or a binary file)."""
    values = commands(_check_finite(stream), stream.controller)
    decimals = _command_decimals(stream.controller)
    with _open_binary(target) as handle:
        for start in range(0, len(values), CHUNK_LINES):
            handle.write(_rows([values[start : start + CHUNK_LINES]], [decimals]))


def write_csv(stream: MotorStream, target) -> None:
    """``NAME.csv``: header, then time_s, angle_rad, velocity_rad_s, command per tick."""
    angles = _check_finite(stream)
    columns = [
        stream.times,
        angles,
        velocity(angles, stream.rate),
        commands(angles, stream.controller),
    ]
    decimals = [
        TIME_DECIMALS,
        ANGLE_DECIMALS,
        VELOCITY_DECIMALS,
        _command_decimals(stream.controller),
    ]
    with _open_binary(target) as handle:
        handle.write(CSV_HEADER.encode("ascii") + b"\n")
        for start in range(0, len(angles), CHUNK_LINES):
            chunk = [c[start : start + CHUNK_LINES] for c in columns]
            handle.write(_rows(chunk, decimals))


def _column(values, dtype=float) -> np.ndarray:
    return np.asarray(values, dtype=dtype).reshape(-1, 1)


def _cells(strings) -> np.ndarray:
    """A MATLAB cell column of strings (k, 1)."""
    cells = np.empty((len(strings), 1), dtype=object)
    for i, s in enumerate(strings):
        cells[i, 0] = s
    return cells


def mat_variables(stream: MotorStream) -> dict:
    """The variables of ``NAME.mat`` (all columns are (n, 1); see docs/outputs.md)."""
    c = stream.controller
    angle = _column(stream.angles)
    time = _column(stream.times)
    command = _column(commands(stream.angles, c), float)
    onsets = stream.onsets
    return {
        "time": time,
        "angle": angle,
        "velocity": _column(velocity(stream.angles, stream.rate)),
        "command": command,
        "angle_ts": {"time": time, "signals": {"values": angle, "dimensions": 1}},
        "command_ts": {"time": time, "signals": {"values": command, "dimensions": 1}},
        "onsets": {
            "time": _column([o.time for o in onsets]),
            "speed": _column([o.speed for o in onsets]),
            "note": _column([o.note for o in onsets]),
            "stroke": _cells([o.stroke for o in onsets]),
        },
        "markers": {
            "time": _column([m.time for m in stream.markers]),
            "label": _cells([m.label for m in stream.markers]),
            "kind": _cells([m.kind for m in stream.markers]),
        },
        "meta": {
            "name": stream.name,
            "source": stream.source or "",
            "controller": c.name,
            "rate": float(c.rate),
            "counts_per_rad": float(c.counts_per_rad),
            "zero": float(c.zero),
            "direction": float(c.direction),
            "integer": float(c.integer),
            "limits": np.array([[c.min_angle, c.max_angle, c.max_speed, c.max_accel]]),
            "duration": float(stream.duration),
            "strokes": _cells(sorted({o.stroke for o in onsets})),
            "drumc_version": __version__,
        },
    }


def write_mat(stream: MotorStream, path) -> None:
    """``NAME.mat`` (MATLAB v5), written atomically with a fixed header text."""
    import scipy.io  # here, not at the top: it costs 0.1 s of start-up for every command

    with atomic_path(path) as tmp:
        scipy.io.savemat(tmp, mat_variables(stream), oned_as="column", do_compression=False)
        # savemat stamps the creation time into the 116-byte header text; a fixed
        # text keeps the bytes reproducible (MATLAB ignores this text).
        with open(tmp, "r+b") as f:
            f.write(MAT_HEADER.ljust(116))


@register("controller", ".controller.txt", "motor commands, one per line at the controller rate")
def _write_text(stream: MotorStream, path, options: dict) -> None:
    write_controller_text(stream, path)


@register("csv", ".csv", "time, angle, velocity and command per control tick (CSV)")
def _write_csv(stream: MotorStream, path, options: dict) -> None:
    write_csv(stream, path)


@register("mat", ".mat", "signals, onsets, markers and scaling for MATLAB/Simulink (.mat)")
def _write_mat(stream: MotorStream, path, options: dict) -> None:
    write_mat(stream, path)
