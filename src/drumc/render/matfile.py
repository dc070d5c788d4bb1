"""MATLAB v5 files whose long columns are written block by block.

``scipy.io.savemat`` needs every variable as one array, so a four-hour
stream's 22 columns of 14 million doubles would all sit in memory at once.
A v5 file is a 128-byte header and then one *data element* per variable,
each a tag (type, byte count) and its contents; the byte count of an n×1
double column is known from n alone.  So the file is laid out first — every
long column a hole of n·8 bytes at a known offset — and the holes are filled
in one pass over the stream's blocks.  The small variables (onsets, markers,
meta: structs of short columns, cell columns of strings, text and scalars)
are laid out here too, as ``scipy.io.savemat`` lays them out: importing
scipy.io for them cost a quarter of a second of every cold build.  The
bytes are those ``savemat(..., oned_as="column", do_compression=False)``
writes of the same variables (``tests/test_mat_blocks.py`` compares them),
so files stay byte-identical to earlier versions and load with
``scipy.io.loadmat``, MATLAB and Octave as before.  Why not MATLAB's HDF5-based v7.3 (h5py): it
would change the format of every file, add a compiled dependency, and
HDF5's object headers make byte-identical rebuilds hard to guarantee.

The v5 limit: each variable under 2³¹ bytes for MATLAB (a ``*_ts`` struct
holds two columns: 16 bytes a sample, far above the 4-hour limit's 14.4
million samples, 230 MB).
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from dataclasses import dataclass
from typing import BinaryIO

import numpy as np

# Data types and array classes of the v5 format (MATLAB's "MAT-File Format", table 1-1, 1-3).
MI_INT8, MI_INT32, MI_UINT32, MI_DOUBLE, MI_INT64, MI_MATRIX, MI_UTF8 = 1, 5, 6, 9, 12, 14, 16
MX_CELL, MX_STRUCT, MX_CHAR, MX_DOUBLE, MX_INT64 = 1, 2, 4, 6, 14
# numpy dtype → (data type, array class) of the numeric arrays written here.
NUMERIC = {"<f8": (MI_DOUBLE, MX_DOUBLE), "<i8": (MI_INT64, MX_INT64)}
HEADER_TEXT = 116  # bytes of descriptive text at the start of the file
# After the text: subsystem offset (unused, 8 zero bytes), version 0x0100, endian "IM".
HEADER_TAIL = bytes(8) + struct.pack("<H", 0x0100) + b"IM"


@dataclass(frozen=True)
class Column:
    """An n×1 double matrix whose values come from the channel ``key``, block by block."""

    key: str
    length: int


@dataclass(frozen=True)
class Struct:
    """A 1×1 struct of named fields (each any Value)."""

    fields: tuple[tuple[str, Value], ...]


@dataclass(frozen=True)
class Hole:
    """``length`` doubles of channel ``key``, filled after the layout is written."""

    key: str
    length: int


Part = bytes | Hole
# Besides the block-wise columns: what savemat takes of the small variables, a
# dict (a 1×1 struct), a numeric array or scalar, an object array (a cell array),
# a str (a char row).
Value = Column | Struct | int | float | str | dict | np.ndarray


def element(mdtype: int, data: bytes) -> bytes:
    """A data element: the small form (data in the tag) up to 4 bytes, else tag, data, padding."""
    if len(data) <= 4:
        return struct.pack("<I", len(data) << 16 | mdtype) + data.ljust(4, b"\0")
    return struct.pack("<II", mdtype, len(data)) + data + bytes(-len(data) % 8)


def _matrix(mclass: int, dims: tuple[int, int], name: bytes, body: list[Part]) -> list[Part]:
    """A matrix element: tag, array flags, dimensions, name, then ``body``."""
    head = (
        struct.pack("<IIII", MI_UINT32, 8, mclass, 0)
        + element(MI_INT32, struct.pack("<ii", *dims))
        + element(MI_INT8, name)
    )
    size = len(head) + sum(len(p) if isinstance(p, bytes) else 8 * p.length for p in body)
    return [struct.pack("<II", MI_MATRIX, size) + head, *body]


def parts(value: Value, name: bytes = b"") -> list[Part]:
    """The bytes of ``value`` as a (sub-)variable named ``name``, holes for its columns."""
    if isinstance(value, Column):
        n = value.length
        if n == 0:  # savemat writes an empty column's data in the small form
            return _matrix(MX_DOUBLE, (0, 1), name, [element(MI_DOUBLE, b"")])
        data_tag = struct.pack("<II", MI_DOUBLE, 8 * n)
        return _matrix(MX_DOUBLE, (n, 1), name, [data_tag, Hole(value.key, n)])
    if isinstance(value, Struct):
        names = [field.encode("ascii") for field, _ in value.fields]
        width = max(len(f) for f in names) + 1
        body: list[Part] = [
            element(MI_INT32, struct.pack("<i", width)),
            element(MI_INT8, b"".join(f.ljust(width, b"\0") for f in names)),
        ]
        for _, field in value.fields:
            body += parts(field)
        return _matrix(MX_STRUCT, (1, 1), name, body)
    if isinstance(value, dict):
        return parts(Struct(tuple(value.items())), name)
    if isinstance(value, str):
        return _char(value, name)
    array = np.asarray(value)  # a Python int is a 1×1 int64, a float a 1×1 double
    dims = _dims(array.shape)
    if array.dtype == object:  # a cell array, its cells in column-major order
        body = [p for cell in array.flatten(order="F") for p in parts(cell)]
        return _matrix(MX_CELL, dims, name, body)
    if array.dtype.str not in NUMERIC:
        raise TypeError(f"internal error: no .mat layout for {array.dtype} ({name!r})")
    mdtype, mclass = NUMERIC[array.dtype.str]
    return _matrix(mclass, dims, name, [element(mdtype, array.tobytes(order="F"))])


def _dims(shape: tuple[int, ...]) -> tuple[int, int]:
    """MATLAB's dimensions of an array: a scalar is 1×1, a vector a column."""
    if len(shape) == 2:
        return shape[0], shape[1]
    if len(shape) > 2:
        raise TypeError(f"internal error: no .mat layout for an array of shape {shape}")
    return (shape[0], 1) if shape else (1, 1)


def _char(text: str, name: bytes) -> list[Part]:
    """A char row: its dimensions count characters, its data is their UTF-8.

    An empty text is a 0×0 char array, as savemat writes it (MATLAB cannot tell
    an empty string from no string)."""
    dims = (1, len(text)) if text else (0, 0)
    return _matrix(MX_CHAR, dims, name, [element(MI_UTF8, text.encode("utf-8"))])


Blocks = Iterable[tuple[int, dict[str, np.ndarray]]]


def write_v5(
    handle: BinaryIO,
    text: bytes,
    variables: list[tuple[str, Value]],
    blocks: Blocks,
) -> None:
    """A v5 file of ``variables`` (name, value) in order, to a seekable binary ``handle``.

    Every value is laid out first, holes for the Columns; ``blocks`` then
    yields (first sample, {key: values}) for consecutive stretches of every
    channel a Column names.
    """
    handle.write(text.ljust(HEADER_TEXT)[:HEADER_TEXT] + HEADER_TAIL)
    holes: dict[str, list[int]] = {}
    for name, value in variables:
        for part in parts(value, name.encode("latin-1")):
            if isinstance(part, bytes):
                handle.write(part)
            else:
                holes.setdefault(part.key, []).append(handle.tell())
                handle.seek(8 * part.length, 1)
    end = handle.tell()
    handle.truncate(end)  # a file ending in a hole is still its full length
    for start, values in blocks:
        for key, offsets in holes.items():
            data = np.ascontiguousarray(values[key], dtype="<f8").tobytes()
            for offset in offsets:
                handle.seek(offset + 8 * start)
                handle.write(data)
    handle.seek(end)
