"""Compile-time benchmark: generated scores of 1k, 10k and 100k notes.

Prints, per score size, the seconds spent in each stage with the strokes
already simulated (the disk cache is warmed first), and the time per note,
which stays flat when the compile grows linearly.

    .venv/bin/python bench/compile.py [--sizes 1000,10000,100000]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from drumc import frontend
from drumc.assemble import assemble
from drumc.controller import Controller
from drumc.program import PlacedNote, Program
from drumc.realize import realize
from drumc.safety import verify

# Short, varied material (every transform; most notes need a preparation), so
# that 100k notes stay within the 4-hour limit of a score.
PATTERN = (
    ("single", "stretch=0.2"),
    ("single", "stretch=0.25 reverse"),
    ("prep", "stretch=0.02 range=0..0.1"),
    ("single", "stretch=0.3 range=-0.2623..0.2"),
    ("prep", "stretch=0.02 range=0.05..0.1 reverse"),
)
GAP_S = 0.02  # silence after each note, room for its successor's preparation


def score_text(n: int) -> str:
    lines = ['orchestra "rdp"', "home 0rad"]
    for i in range(n):
        stroke, extra = PATTERN[i % len(PATTERN)]
        start = "0.5s" if i == 0 else f"+{GAP_S:g}s"
        lines.append(f"i {start} {stroke} {extra}".rstrip())
    return "\n".join(lines) + "\n"


def hand_program(n: int) -> Program:
    """The same material as ``score_text``, placed without the language stages."""
    notes, t = [], 0.5
    for i in range(n):
        stroke, extra = PATTERN[i % len(PATTERN)]
        spec = frontend.stroke(stroke)
        kw = dict(stretch=1.0, range=None, reverse="reverse" in extra)
        for word in extra.split():
            if word.startswith("stretch="):
                kw["stretch"] = float(word[8:])
            if word.startswith("range="):
                kw["range"] = tuple(float(v) for v in word[6:].split(".."))
        notes.append(PlacedNote(i, t, stroke, spec, **kw))
        t += round(spec.length_samples * kw["stretch"]) / 1000 + GAP_S
    return Program("bench", "bench.drum", tuple(notes), (), Controller(), None, 0.0)


def timed(fn, *args):
    start = time.perf_counter()
    value = fn(*args)
    return value, time.perf_counter() - start


def back_half(program: Program) -> dict[str, float]:
    phrases, t_realize = timed(realize, program)
    assembly, t_assemble = timed(assemble, phrases, program)
    _, t_verify = timed(verify, assembly)
    return {"realize": t_realize, "assemble": t_assemble, "verify": t_verify}


def front_half(n: int, folder: Path):
    from drumc.frontend import load_program

    path = folder / f"bench{n}.drum"
    path.write_text(score_text(n), encoding="utf-8")
    return timed(load_program, path)


REPEATS = 3  # small scores: the median of three runs, to damp a shared machine's noise


def _run(n: int, folder: Path):
    program, t_front = front_half(n, folder)
    return t_front, back_half(program)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1000,10000,100000")
    sizes = [int(s) for s in parser.parse_args().sizes.split(",")]
    os.environ.setdefault("DRUMC_CACHE_DIR", tempfile.mkdtemp(prefix="drumc-bench-cache-"))
    back_half(hand_program(len(PATTERN)))  # warm the stroke cache
    with tempfile.TemporaryDirectory() as tmp:
        front_half(len(PATTERN), Path(tmp))  # build the parser once, as a long session would
    print(
        f"{'notes':>7} {'parse+place':>12} {'realize':>8} {'assemble':>9} {'verify':>7} "
        f"{'total':>7} {'us/note':>8}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            runs = [_run(n, Path(tmp)) for _ in range(REPEATS if n <= 10_000 else 1)]
            t_front, stages = sorted(runs, key=lambda r: r[0] + sum(r[1].values()))[len(runs) // 2]
            total = sum(stages.values()) + t_front
            print(
                f"{n:>7} {t_front:>12.3f} {stages['realize']:>8.3f} {stages['assemble']:>9.3f} "
                f"{stages['verify']:>7.3f} {total:>7.3f} {1e6 * total / n:>8.1f}"
            )


if __name__ == "__main__":
    main()
