"""Controller files: the stream as the arm's host computer loads it.

The thesis's "output scaling module" turns each angle into a motor command,

    command = zero + direction · angle · counts_per_rad

rounded to the nearest integer (ties to even) when the controller block says
``integer``.  Three files carry it:

- ``NAME.controller.txt``: one command per line, one line per control tick;
- ``NAME.csv``: ``CSV_HEADER`` per tick: the commands with the feedforward
  and scheduling channels of :mod:`drumc.render.channels`;
- ``NAME.mat``: MATLAB v5 file with the same channels, the onsets, the
  markers, the scaling and the limits, ready for ``load`` or a Simulink From
  Workspace block.

Numbers are written in fixed precision (trailing zeros dropped) by array
operations, so the same stream gives byte-identical files, quickly.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from .. import __version__
from ..controller import Controller
from ..errors import DrumcError
from ..outputs import atomic_path, open_binary
from ..stream import ANGLE_DECIMALS, MotorStream, round_inside, written
from . import register
from .channels import Channels, channel_blocks
from .matfile import Column, Struct, Value, write_v5
from .text import rows

# command stays the 4th column it always was: positional readers keep working.
CSV_HEADER = "time_s,angle_rad,velocity_rad_s,command,accel_rad_s2,impact,note,grip_m_s2"
# Lines formatted at a time: bounds memory for long streams (a CSV or trajectory
# block's channels, text and bytes are ~250 bytes a line, so ~4 MB a block).
CHUNK_LINES = 1 << 14
# Fraction digits written: far below the encoder's resolution and the solver's error.
TIME_DECIMALS = 6  # s: exact for any rate that divides 1 MHz
VELOCITY_DECIMALS = 6  # rad/s
ACCEL_DECIMALS = 3  # rad/s²
GRIP_DECIMALS = 6  # m/s²
COMMAND_DECIMALS = 6  # counts, when the controller takes float commands
LOOP_DECIMALS = 9  # N·m and PID gains (the preview's gain tables keep full precision)
MAT_HEADER = f"MATLAB 5.0 MAT-file, written by drumc {__version__}".encode("ascii")


def commands(
    angles: np.ndarray, controller: Controller, envelope: tuple[float, float] | None = None
) -> np.ndarray:
    """Motor commands for angles (n,) rad: int64 (n,) if ``controller.integer``, else float64.

    With ``envelope`` (lowest, highest angle; ``MotorStream.envelope``) a
    command that rounding would put beyond a limit is the nearest count, or
    COMMAND_DECIMALS step, on the safe side of it.
    """

    def scaled(a):
        return controller.zero + controller.direction * controller.counts_per_rad * a

    per_unit = 1.0 if controller.integer else 10.0**COMMAND_DECIMALS
    values = scaled(np.asarray(angles, dtype=float)) * per_unit
    low, high = sorted(scaled(np.array(envelope or (-np.inf, np.inf))) * per_unit)
    rounded = round_inside(values, low, high)
    return rounded.astype(np.int64) if controller.integer else rounded / per_unit


def _command_decimals(controller: Controller) -> int:
    return 0 if controller.integer else COMMAND_DECIMALS


def write_controller_text(stream: MotorStream, target) -> None:
    """``NAME.controller.txt``: one command per line (to a path, atomically, or a binary file)."""
    decimals = _command_decimals(stream.controller)
    with open_binary(target) as handle:
        for block in stream.blocks(CHUNK_LINES):
            finite_block(stream, block)
            # From the angles as written, so a host recomputing commands from
            # NAME.angles.txt agrees.
            angles = written(block.angles, stream.envelope)
            values = commands(angles, stream.controller, stream.envelope)
            handle.write(rows([values], [decimals]))


def finite_block(stream: MotorStream, block) -> None:
    """A DrumcError naming the first non-finite sample of ``block``, if any."""
    if not np.all(np.isfinite(block.angles)):
        bad = block.start + int(np.flatnonzero(~np.isfinite(block.angles))[0])
        raise DrumcError(f"stream {stream.name!r} has a non-finite angle at sample {bad}")


def csv_columns(
    ch: Channels, controller: Controller, envelope: tuple[float, float]
) -> tuple[list[np.ndarray], list[int]]:
    """The (n,) columns of ``NAME.csv`` in ``CSV_HEADER`` order, with their decimals."""
    columns = [
        ch.time,
        ch.written,
        ch.velocity,
        commands(ch.written, controller, envelope),
        ch.accel,
        ch.impact,
        ch.note,
        ch.grip,
    ]
    decimals = [
        TIME_DECIMALS,
        ANGLE_DECIMALS,
        VELOCITY_DECIMALS,
        _command_decimals(controller),
        ACCEL_DECIMALS,
        0,
        0,
        GRIP_DECIMALS,
    ]
    return columns, decimals


def loop_columns(options: dict) -> list[tuple[str, LoopChannel, int]]:
    """(header, values, decimals) of the closed-loop channels ``drumc build`` was given:
    the feedforward torque (``options["torque"]``, with a plant) and the gain schedule
    (``options["gains"]``, (n, 3) kp, ki, kd, or a function (lo, hi) → (hi − lo, 3), with
    ``--gains``).  Each values is an (n,) array or a function (lo, hi) → its (hi − lo,)
    samples (``window``)."""
    out: list[tuple[str, LoopChannel, int]] = []
    if options.get("torque") is not None:
        out.append(("torque_nm", options["torque"], LOOP_DECIMALS))
    gains = options.get("gains")
    if gains is not None:
        for i, name in enumerate(("kp", "ki", "kd")):
            out.append((name, _gain_column(gains, i), LOOP_DECIMALS))
    return out


def _gain_column(gains, i: int) -> LoopChannel:
    """Column i of a (n, 3) schedule, or of each window a schedule function gives."""
    if callable(gains):
        return lambda lo, hi: gains(lo, hi)[:, i]
    return np.asarray(gains)[:, i]


LoopChannel = np.ndarray | Callable[[int, int], np.ndarray]


def window(values: LoopChannel, lo: int, hi: int) -> np.ndarray:
    """Samples lo..hi of a loop channel (an array, or a function producing them)."""
    return values(lo, hi) if callable(values) else np.asarray(values)[lo:hi]


def write_csv(stream: MotorStream, target, options: dict | None = None) -> None:
    """``NAME.csv``: the ``CSV_HEADER`` line (plus any ``loop_columns``), then one row per tick."""
    extra = loop_columns(options or {})
    header = ",".join([CSV_HEADER] + [name for name, _, _ in extra])
    with open_binary(target) as handle:
        handle.write(header.encode("ascii") + b"\n")
        for ch in channel_blocks(stream, CHUNK_LINES):
            columns, decimals = csv_columns(ch, stream.controller, stream.envelope)
            stop = ch.start + len(ch.time)
            columns += [window(values, ch.start, stop) for _, values, _ in extra]
            decimals += [d for _, _, d in extra]
            handle.write(rows(columns, decimals))


def _column(values, dtype=float) -> np.ndarray:
    return np.asarray(values, dtype=dtype).reshape(-1, 1)


def _cells(strings) -> np.ndarray:
    """A MATLAB cell column of strings (k, 1)."""
    cells = np.empty((len(strings), 1), dtype=object)
    for i, s in enumerate(strings):
        cells[i, 0] = s
    return cells


MAT_SIGNALS = ("angle", "velocity", "accel", "command", "impact", "note", "grip")


def _ts(n: int, key: str) -> Struct:
    """A Simulink "structure with time" for a From Workspace block."""
    return Struct(
        (
            ("time", Column("time", n)),
            ("signals", Struct((("values", Column(key, n)), ("dimensions", 1)))),
        )
    )


def mat_variables(stream: MotorStream, loops: tuple[str, ...] = ()) -> list[tuple[str, Value]]:
    """The variables of ``NAME.mat`` in file order (see docs/outputs.md): the (n, 1)
    channels as :class:`Column` (filled by :func:`mat_blocks`), the rest as the
    values savemat would take.  ``loops``: the names of the closed-loop channels, appended last."""
    c, n, onsets = stream.controller, stream.length, stream.onsets
    signals = [(name, Column(name, n)) for name in MAT_SIGNALS]
    onset_struct = {
        "time": _column(onsets.times),
        "speed": _column(onsets.speeds),
        "note": _column(onsets.notes),
        "stroke": _cells(onsets.strokes()),
    }
    markers = {
        "time": _column([m.time for m in stream.markers]),
        "label": _cells([m.label for m in stream.markers]),
        "kind": _cells([m.kind for m in stream.markers]),
    }
    meta = {
        "name": stream.name,
        # The file name only: the .mat stays byte-identical wherever it is built.
        "source": source_name(stream.source),
        "controller": c.name,
        "rate": float(c.rate),
        "counts_per_rad": float(c.counts_per_rad),
        "zero": float(c.zero),
        "direction": float(c.direction),
        "integer": float(c.integer),
        "limits": np.array([[c.min_angle, c.max_angle, c.max_speed, c.max_accel]]),
        "min_angle": float(c.min_angle),
        "max_angle": float(c.max_angle),
        "max_speed": float(c.max_speed),
        "max_accel": float(c.max_accel),
        "samples": float(n),
        "duration": float(stream.duration),
        "strokes": _cells(sorted(set(onsets.strokes()))),
        "drumc_version": __version__,
    }
    variables: list[tuple[str, Value]] = [("time", Column("time", n)), *signals]
    variables += [(f"{name}_ts", _ts(n, name)) for name in MAT_SIGNALS]
    variables += [("onsets", onset_struct), ("markers", markers), ("meta", meta)]
    for name in loops:
        variables += [(name, Column(name, n)), (f"{name}_ts", _ts(n, name))]
    return variables


def mat_blocks(stream: MotorStream, loops) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    """(first sample, {channel: values}) of every block, for :func:`mat_variables`' columns."""
    c = stream.controller
    for ch in channel_blocks(stream, CHUNK_LINES):
        stop = ch.start + len(ch.time)
        values = {
            "time": ch.time,
            "angle": ch.angle,
            "velocity": ch.velocity,
            "accel": ch.accel,
            "command": commands(ch.written, c, stream.envelope),
            "impact": ch.impact,
            "note": ch.note,
            "grip": ch.grip,
        }
        values |= {name: window(channel, ch.start, stop) for name, channel, _ in loops}
        yield ch.start, values


def source_name(source: str | None) -> str:
    """The score's file name ("" for a score given as text)."""
    if not source or source.startswith("<"):
        return ""
    return Path(source).name


def write_mat(stream: MotorStream, path, options: dict | None = None) -> None:
    """``NAME.mat`` (MATLAB v5), written atomically, its columns block by block
    (:mod:`drumc.render.matfile`), with a fixed header text."""
    loops = loop_columns(options or {})
    variables = mat_variables(stream, tuple(name for name, _, _ in loops))
    with atomic_path(path) as tmp, open(tmp, "w+b") as handle:
        # The header text is fixed, not savemat's creation time: reproducible bytes
        # (MATLAB ignores this text).
        write_v5(handle, MAT_HEADER, variables, mat_blocks(stream, loops))


@register("controller", ".controller.txt", "motor commands, one per line at the controller rate")
def _write_text(stream: MotorStream, path, options: dict) -> None:
    write_controller_text(stream, path)


@register("csv", ".csv", "angle, velocity, command, accel, impact, note, grip per tick (CSV)")
def _write_csv(stream: MotorStream, path, options: dict) -> None:
    write_csv(stream, path, options)


@register("mat", ".mat", "channels, onsets, markers, scaling, limits for MATLAB/Simulink")
def _write_mat(stream: MotorStream, path, options: dict) -> None:
    write_mat(stream, path, options)
