"""Fixed-precision decimal text of whole columns at once, for byte-deterministic files.

Numbers are formatted by array operations into a byte matrix, one row per
line (three digits at a time, from a table), instead of one ``%``-format per
value: the CSV, controller text and ROS 2 trajectory of a long piece are
written in a fraction of a second.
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


# The ASCII digits of 000..999, each group padded to 4 bytes and read as one
# uint32: numbers are cut into groups of three digits, each group looked up in
# one 1-D take, instead of a division and a remainder per digit of a digit matrix.
_GROUPS = np.array([list(b"%03d\0" % k) for k in range(1000)], dtype=np.uint8).view(np.uint32)[:, 0]


def fixed(values: np.ndarray, decimals: int) -> np.ndarray:
    """Decimal text of (m,) values as an (m, w) uint8 matrix, right-aligned, NUL-padded.

    Rounded to ``decimals`` fraction digits; trailing fraction zeros are dropped
    but one is kept ("2.0"), and ``decimals=0`` gives integers.  NUL bytes are
    removed when rows are joined, so each field takes only its own width.
    """
    return np.hstack(_columns(values, decimals))


def _columns(values: np.ndarray, decimals: int) -> list[np.ndarray]:
    """:func:`fixed`'s matrix as the (m, k) blocks it is made of, for one hstack of a line."""
    scale = 10**decimals
    q = np.rint(np.asarray(values, dtype=float) * scale).astype(np.int64)
    whole, frac = np.divmod(np.abs(q), scale)
    width = len(str(int(whole.max()))) if len(q) else 1
    # Leading zeros are NULs, all but the units digit.
    shown = np.ones(len(q), dtype=np.int64)  # digits of the whole part
    for power in range(1, width):
        shown += whole >= 10**power
    digits = _digits(whole, width) * (np.arange(width) >= (width - shown)[:, None])
    parts = [np.where(q < 0, ord("-"), 0).astype(np.uint8)[:, None], digits]
    if decimals:
        # Trailing zeros are NULs, all but the first fraction digit.
        zeros = np.zeros(len(q), dtype=np.int64)
        for power in range(1, decimals + 1):
            zeros += frac % 10**power == 0
        kept = np.maximum(1, decimals - zeros)
        fraction = _digits(frac, decimals) * (np.arange(decimals) < kept[:, None])
        parts += [np.full((len(q), 1), ord("."), dtype=np.uint8), fraction]
    return parts


def _digits(numbers: np.ndarray, width: int) -> np.ndarray:
    """The last ``width`` decimal digits of (m,) non-negative int64 as ASCII, zeros kept."""
    groups = -(-width // 3)
    words = np.empty((len(numbers), groups), dtype=np.uint32)
    rest = numbers
    for g in range(groups - 1, -1, -1):
        rest, group = np.divmod(rest, 1000)
        words[:, g] = _GROUPS.take(group)
    text = words.view(np.uint8).reshape(len(numbers), groups, 4)[:, :, :3]
    return text.reshape(len(numbers), 3 * groups)[:, 3 * groups - width :]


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
    head: tuple[bytes | str | int, ...] = (*literals, *decimals, *(a.dtype.str for a in arrays))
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
        parts += [*_columns(column, d), _literal(literal, n)]
    matrix = np.hstack(parts)
    return matrix[matrix != 0].tobytes()


def rows(columns: list[np.ndarray], decimals: list[int]) -> bytes:
    """CSV rows of equal-length columns, fields joined by commas, lines ended by newlines."""
    return lines([b""] + [b","] * (len(columns) - 1) + [b"\n"], columns, decimals)


def _literal(text: bytes, n: int) -> np.ndarray:
    return np.broadcast_to(np.frombuffer(text, dtype=np.uint8), (n, len(text)))
