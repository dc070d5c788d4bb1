"""Write a synthetic data set consistent with every summary the thesis prints.

The thesis (Ch. 6) gives no raw answers, only: 22 listeners x 10 pairs
(6 "only gravity", 4 "low to high"), incorrect counts with mean 4.227 and
SD 2.6535 (so 93 incorrect in total and a sum of squares of 541), normalised
incorrect 0.4318 / 0.4091 per stroke type (57 and 36 incorrect), and a mean
similarity of 3.2409 (713 in total).  This script draws, from a fixed seed, one
data set that reproduces those figures exactly; confidence ratings are drawn
independently of correctness (the thesis found no correlation).  It is a
test fixture, not the thesis's data.

Run: python tests/data/listen/make_thesis_reconstruction.py
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
LISTENERS, GRAVITY, L2H = 22, 6, 4


def counts(rng) -> tuple[np.ndarray, np.ndarray]:
    while True:
        g = rng.integers(0, GRAVITY + 1, LISTENERS)
        h = rng.integers(0, L2H + 1, LISTENERS)
        x = g + h
        if g.sum() == 57 and h.sum() == 36 and (x**2).sum() == 541:
            return g, h


def similarities(rng) -> np.ndarray:
    while True:
        s = rng.integers(1, 6, LISTENERS * (GRAVITY + L2H))
        if s.sum() == 713:
            return s


def main() -> None:
    rng = np.random.default_rng(6)
    g, h = counts(rng)
    sim = similarities(rng).reshape(LISTENERS, -1)
    key, responses = [], []
    for p in range(LISTENERS):
        kinds = ["only_gravity"] * GRAVITY + ["low_to_high"] * L2H
        wrong = np.zeros(GRAVITY + L2H, bool)
        wrong[rng.choice(GRAVITY, g[p], replace=False)] = True
        wrong[GRAVITY + rng.choice(L2H, h[p], replace=False)] = True
        order = rng.permutation(GRAVITY + L2H)
        for trial, j in enumerate(order, start=1):
            human = "AB"[(p + j) % 2]
            answer = ("AB".replace(human, "")) if wrong[j] else human
            key.append((f"L{p + 1:02d}", trial, human, kinds[j]))
            responses.append(
                (f"L{p + 1:02d}", trial, answer, int(rng.integers(1, 6)), int(sim[p, j]))
            )
    write(HERE / "thesis_key.csv", ("participant", "trial", "human", "stroke_type"), key)
    write(
        HERE / "thesis_responses.csv",
        ("participant", "trial", "answer", "confidence", "similarity"),
        responses,
    )


def write(path: Path, header, rows) -> None:
    with path.open("w", newline="") as handle:
        out = csv.writer(handle, lineterminator="\n")
        out.writerow(header)
        out.writerows(rows)


if __name__ == "__main__":
    main()
