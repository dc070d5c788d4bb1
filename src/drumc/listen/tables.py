"""Reading the CSV tables of a listening test with errors that name file:line:col."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from ..errors import DrumcError, Span
from ..sources import read_text

MAX_CELL = 10_000  # characters: a rating, an id or a comment, never more


@dataclass(frozen=True, slots=True)
class Row:
    """One data row of a CSV table; ``line`` is the 1-based physical line."""

    file: str
    line: int
    values: dict[str, str]
    raw: str
    text: str

    def span(self, column: str | None = None) -> Span:
        return Span(self.file, self.line, self._column(column), text=self.text)

    def error(self, message: str, column: str | None = None) -> DrumcError:
        return DrumcError(message, self.span(column))

    def _column(self, name: str | None) -> int:
        # Only unquoted lines map fields to columns reliably; else point at the line.
        if name is None or '"' in self.raw or name not in self.values:
            return 1
        fields = self.raw.split(",")
        header = list(self.values)
        index = header.index(name)
        if index >= len(fields):
            return len(self.raw) + 1
        return 1 + sum(len(f) + 1 for f in fields[:index])


def read_table(path: str | Path, required: tuple[str, ...]) -> list[Row]:
    """Rows of a CSV file with a header containing at least ``required``.

    Extra columns are kept; cell values are stripped of surrounding spaces;
    rows whose cells are all blank are skipped.
    """
    path = Path(path)
    text = read_text(path, "CSV")
    lines = text.splitlines()
    reader = csv.reader(text.splitlines(keepends=True), strict=True)
    header = [h.strip().lower() for h in _next(reader, path, text, 1) or []]
    missing = [c for c in required if c not in header]
    if missing:
        raise DrumcError(
            f"header lacks column(s) {', '.join(missing)}; expected {','.join(required)}",
            Span(str(path), 1, 1, text=text),
        )
    rows: list[Row] = []
    while True:
        line = reader.line_num + 1  # where the row starts (a quoted cell may span lines)
        cells = _next(reader, path, text, line)
        if cells is None:
            return rows
        if not any(c.strip() for c in cells):
            continue
        values = {h: (cells[i].strip() if i < len(cells) else "") for i, h in enumerate(header)}
        rows.append(Row(str(path), line, values, lines[line - 1], text))


def _next(reader, path: Path, text: str, line: int) -> list[str] | None:
    """The next row's cells (None at the end), or a DrumcError at the row's first line."""
    previous = csv.field_size_limit(MAX_CELL)
    try:
        return next(reader, None)
    except csv.Error as error:
        why = str(error)
        if "field larger" in why:
            why = f"a cell longer than {MAX_CELL:,} characters"
        elif "EOF" in why or "end of data" in why:
            why = "a quoted cell is never closed"
        span = Span(str(path), line, 1, text=text)
        raise DrumcError(f"not a readable CSV row: {why}", span) from None
    finally:
        csv.field_size_limit(previous)
