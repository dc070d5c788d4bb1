"""Answer key + filled-in response sheets → one validated table of trials."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DrumcError, raise_collected, shorten
from .tables import Row, read_table

KEY_COLUMNS = ("participant", "trial", "human", "stroke_type")
RESPONSE_COLUMNS = ("participant", "trial", "answer", "confidence", "similarity")
SCALE = (1, 5)  # confidence and similarity ratings, inclusive
Answer = tuple[str, int, int, str]  # answer, confidence, similarity, and where: "file:line"


@dataclass(frozen=True, eq=False)
class Trials:
    """All answered trials, one entry per (participant, trial); arrays of shape (n,)."""

    participant: np.ndarray  # str
    trial: np.ndarray  # int
    stroke_type: np.ndarray  # str
    correct: np.ndarray  # bool: the listener picked the human's file
    confidence: np.ndarray  # int, 1..5
    similarity: np.ndarray  # int, 1..5

    def __len__(self) -> int:
        return len(self.trial)


def load_trials(responses: list[str | Path], key: str | Path) -> Trials:
    """Read and cross-check the key and every response file; all errors together."""
    errors: list[DrumcError] = []
    truth = _read_key(key, errors)
    answers: dict[tuple[str, int], Answer] = {}
    for path in responses:
        _read_responses(path, truth, answers, errors)
    for ident, (row, _, _) in truth.items():
        if ident not in answers:
            errors.append(row.error(f"no response for participant {ident[0]!r} trial {ident[1]}"))
    raise_collected(errors)
    order = sorted(answers, key=lambda i: (i[0], i[1]))
    return Trials(
        participant=np.array([i[0] for i in order]),
        trial=np.array([i[1] for i in order], dtype=int),
        stroke_type=np.array([truth[i][2] for i in order]),
        correct=np.array([answers[i][0] == truth[i][1] for i in order], dtype=bool),
        confidence=np.array([answers[i][1] for i in order], dtype=int),
        similarity=np.array([answers[i][2] for i in order], dtype=int),
    )


def _read_key(path, errors) -> dict[tuple[str, int], tuple[Row, str, str]]:
    truth: dict[tuple[str, int], tuple[Row, str, str]] = {}
    for row in read_table(path, KEY_COLUMNS):
        ident = _identity(row, errors)
        human = _choice(row, "human", errors)
        stroke_type = row.values["stroke_type"]
        if not stroke_type:
            errors.append(row.error("stroke_type is empty", "stroke_type"))
        if ident is None or human is None or not stroke_type:
            continue
        if ident in truth:
            errors.append(
                row.error(
                    f"duplicate key entry for participant {ident[0]!r} trial {ident[1]} "
                    f"(first at line {truth[ident][0].line})",
                    "trial",
                )
            )
            continue
        truth[ident] = (row, human, stroke_type)
    if not truth and not errors:
        errors.append(DrumcError(f"{path}: the answer key has no trials"))
    return truth


def _read_responses(path, truth, answers, errors) -> None:
    for row in read_table(path, RESPONSE_COLUMNS):
        ident = _identity(row, errors)
        answer = _choice(row, "answer", errors)
        confidence = _rating(row, "confidence", errors)
        similarity = _rating(row, "similarity", errors)
        if ident is None:
            continue
        if ident not in truth:
            errors.append(
                row.error(
                    f"participant {ident[0]!r} trial {ident[1]} is not in the answer key", "trial"
                )
            )
        elif ident in answers:
            errors.append(
                row.error(
                    f"second response for participant {ident[0]!r} trial {ident[1]} "
                    f"(first at {answers[ident][3]})",
                    "trial",
                )
            )
        elif None not in (answer, confidence, similarity):
            answers[ident] = (answer, confidence, similarity, f"{row.file}:{row.line}")


def _identity(row: Row, errors) -> tuple[str, int] | None:
    participant = row.values["participant"]
    if not participant:
        errors.append(row.error("participant is empty", "participant"))
        return None
    text = row.values["trial"]
    try:
        trial = int(text) if text.isascii() and len(text) <= 9 else 0
    except ValueError:
        trial = 0
    if trial < 1:
        errors.append(
            row.error(f"trial must be a whole number >= 1 (got {shorten(text)!r})", "trial")
        )
        return None
    return participant, trial


def _choice(row: Row, column: str, errors) -> str | None:
    value = row.values[column].upper()
    if value in ("A", "B"):
        return value
    what = "missing" if not value else f"{shorten(row.values[column])!r} is not A or B"
    errors.append(row.error(f"{column}: {what}", column))
    return None


def _rating(row: Row, column: str, errors) -> int | None:
    text = row.values[column]
    lo, hi = SCALE
    # ASCII digits only: '²'.isdigit() is true, and int('²') fails.
    if text.isascii() and text.isdigit() and len(text) <= 9 and lo <= int(text) <= hi:
        return int(text)
    what = "missing" if not text else f"{shorten(text)!r} is not a whole number"
    errors.append(row.error(f"{column}: {what} in {lo}..{hi}", column))
    return None
