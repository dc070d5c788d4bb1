"""Fixed-precision decimal text of whole columns at once, for byte-deterministic files.

Numbers are formatted by array operations into a byte matrix, one row per
line, instead of one ``%``-format per value: the CSV, controller text and
ROS 2 trajectory of a long piece are written in a fraction of a second.
"""

from __future__ import annotations

import functools

import numpy as np

from .. import memo

MEMO_ROWS = 2048  # rows per block a watch session keeps formatted between builds
# Rows formatted per array pass: the digit matrices of a pass are ~10 bytes per
# character, so this bounds the transient arrays (~8 MB for a CSV row) whatever
# block the caller hands over.
PASS_ROWS = 8192


def fixed(values: np.ndarray, decimals: int) -> np.ndarray:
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
    # Each part as bytes at once: the int64 digit matrices are 8 times larger.
    parts = [
        np.where(q < 0, ord("-"), 0).astype(np.uint8)[:, None],
        np.where(leading, 0, 48 + whole[:, None] // powers % 10).astype(np.uint8),
    ]
    if decimals:
        fpowers = 10 ** np.arange(decimals - 1, -1, -1, dtype=np.int64)
        trailing = frac[:, None] % (10 * fpowers) == 0
        trailing[:, 0] = False
        parts.append(np.full((len(q), 1), ord("."), dtype=np.uint8))
        parts.append(np.where(trailing, 0, 48 + frac[:, None] // fpowers % 10).astype(np.uint8))
    return np.hstack(parts)


def lines(literals: list[bytes], columns: list[np.ndarray], decimals: list[int]) -> bytes:
    """Lines ``literals[0] column0 literals[1] column1 ... literals[-1]``, one per row.

    literals: len(columns) + 1 byte strings (free of NUL bytes), the text around
    the fields, the last one usually ending the line; columns: equal-length (m,)
    arrays, each written with its ``decimals`` as in :func:`fixed`.

    In a watch session (``memo.blocks()``) the rows are formatted in blocks of
    ``MEMO_ROWS``, each looked up by the bytes of its values: rows format
    independently, so the joined text is the same.
    """
    active = memo.blocks()
    if active is None or len(columns[0]) <= MEMO_ROWS:
        n = len(columns[0])
        if n <= PASS_ROWS:
            return _lines(literals, columns, decimals)
        return b"".join(
            _lines(literals, [c[r : r + PASS_ROWS] for c in columns], decimals)
            for r in range(0, n, PASS_ROWS)
        )
    arrays = [np.ascontiguousarray(c) for c in columns]
    head = (*literals, *decimals, *(a.dtype.str for a in arrays))
    blocks = []
    for b0 in range(0, len(arrays[0]), MEMO_ROWS):
        block = [a[b0 : b0 + MEMO_ROWS] for a in arrays]
        key = ("lines", memo.digest(*head, *(a.tobytes() for a in block)))
        blocks.append(active.get(key, functools.partial(_lines, literals, block, decimals)))
    return b"".join(blocks)


def _lines(literals: list[bytes], columns: list[np.ndarray], decimals: list[int]) -> bytes:
    n = len(columns[0])
    parts = [_literal(literals[0], n)]
    for column, d, literal in zip(columns, decimals, literals[1:], strict=True):
        parts += [fixed(column, d), _literal(literal, n)]
    matrix = np.hstack(parts)
    return matrix[matrix != 0].tobytes()


def rows(columns: list[np.ndarray], decimals: list[int]) -> bytes:
    """CSV rows of equal-length columns, fields joined by commas, lines ended by newlines."""
    return lines([b""] + [b","] * (len(columns) - 1) + [b"\n"], columns, decimals)


def _literal(text: bytes, n: int) -> np.ndarray:
    return np.broadcast_to(np.frombuffer(text, dtype=np.uint8), (n, len(text)))
