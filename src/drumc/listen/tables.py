"""Reading the CSV tables of a listening test with errors that name file:line:col."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from ..errors import DrumcError, Span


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
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise DrumcError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DrumcError(f"{path}: cannot read: {exc}") from None
    lines = text.splitlines()
    reader = csv.reader(text.splitlines(keepends=True))
    header = [h.strip().lower() for h in next(reader, [])]
    missing = [c for c in required if c not in header]
    if missing:
        raise DrumcError(
            f"header lacks column(s) {', '.join(missing)}; expected {','.join(required)}",
            Span(str(path), 1, 1, text=text),
        )
    rows = []
    for cells in reader:
        line = reader.line_num
        if not any(c.strip() for c in cells):
            continue
        values = {h: (cells[i].strip() if i < len(cells) else "") for i, h in enumerate(header)}
        rows.append(Row(str(path), line, values, lines[line - 1], text))
    return rows
