"""The stream itself and its impacts, as plain text: ``NAME.angles.txt`` and ``NAME.onsets.csv``.

Both are byte-deterministic: the angles in rad with ``%.9f``, one sample per
line, rounded toward the safe side at the limits
(``MotorStream.written_angles``); one CSV row per impact with its score line.
"""

from __future__ import annotations

import csv
import functools

from .. import memo
from ..stream import MotorStream, written
from . import Options, register
from .text import MEMO_ROWS

ANGLE_BLOCK = 65536  # samples formatted per write: bounded memory, few calls


@register("angles", ".angles.txt", "the motor-angle stream, rad, one sample per line")
def write_angles(stream: MotorStream, path: str, options: Options) -> None:
    """The stream in rad, one sample per line, ``%.9f``."""
    active = memo.blocks()
    # A watch session keeps the text of smaller blocks, looked up by their values.
    size = ANGLE_BLOCK if active is None else MEMO_ROWS
    with open(path, "w", encoding="ascii", newline="\n") as handle:
        for samples in stream.blocks(size):
            block = written(samples.angles, stream.envelope)
            if active is None:
                handle.write(_angle_text(block))
            else:
                key = ("angles", memo.digest(block.tobytes()))
                handle.write(active.get(key, functools.partial(_angle_text, block)))


def _angle_text(block) -> str:
    values = block.tolist()
    # One %-format per block is several times faster than np.savetxt.
    return ("%.9f\n" * len(values)) % tuple(values)


@register("onsets", ".onsets.csv", "impact times and speeds with their score lines")
def write_onsets(stream: MotorStream, path: str, options: Options) -> None:
    """One row per impact: time, speed, note index, stroke, and the score line/column;
    a kit's (``options["kit"]``) also the arm and the drum."""
    kit = options.get("kit") is not None
    with open(path, "w", encoding="utf-8", newline="") as handle:
        out = csv.writer(handle, lineterminator="\n")
        header = ["time_s", "speed_rad_s", "note", "stroke", "line", "column"]
        out.writerow(header + ["arm", "drum"] if kit else header)
        for o in stream.onsets:  # built one at a time from the stream's columns
            line, column = (o.span.line, o.span.column) if o.span else ("", "")
            row = [f"{o.time:.9f}", f"{o.speed:.6f}", o.note, o.stroke, line, column]
            out.writerow(row + [o.arm, o.drum] if kit else row)
