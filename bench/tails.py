"""Tails benchmark: a 16th-note grid of singles at 100 bpm, every tail cut.

A generated metric score of 10k notes (``i BAR:BEAT single``, four to the
beat), impact-anchored as metric notes are: each single rings longer than the
150 ms to the next note, so every tail but the last gives way (``drumc.tails``
searches the cut and the move from the stick's state).  Prints the seconds
from reading the score to the assembled stream (parse, resolve, place,
realize, assemble; the stroke cache warmed first), the assembler's share, and
the cost per note.  The issue sets no target: the figures are for the lead to
compare on a quiet machine.

    .venv/bin/python bench/tails.py [--notes 10000]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from drumc.assemble import assemble
from drumc.frontend import load_program
from drumc.realize import realize

PER_BAR = 16  # 16ths in a 4/4 bar
REPEATS = 3  # the median of three runs, to damp a shared machine's noise


def score_text(n: int) -> str:
    lines = ['orchestra "rdp"', "home 0rad", "origin 0.5s", "tempo 100"]
    for i in range(n):
        bar, sixteenth = divmod(i, PER_BAR)
        lines.append(f"i {bar + 1}:{1 + sixteenth / 4:g} single")
    return "\n".join(lines) + "\n"


def run(path: Path) -> tuple[float, float, int, int]:
    """(parse→assemble s, assemble s, notes, notes cut) for the score at ``path``."""
    start = time.perf_counter()
    program = load_program(path)
    phrases = realize(program)
    mid = time.perf_counter()
    assembly = assemble(phrases, program)
    end = time.perf_counter()
    lengths = {p.note.index: len(p.result.angles) for p in phrases}
    notes = [s for s in assembly.segments if s.kind == "note"]
    cut = sum(1 for s in notes if s.stop - s.start < lengths[s.note])
    return end - start, end - mid, len(notes), cut


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--notes", type=int, default=10_000)
    n = parser.parse_args().notes
    os.environ.setdefault("DRUMC_CACHE_DIR", tempfile.mkdtemp(prefix="drumc-bench-cache-"))
    with tempfile.TemporaryDirectory() as tmp:
        warm = Path(tmp) / "warm.drum"
        warm.write_text(score_text(PER_BAR), encoding="utf-8")
        run(warm)  # simulate the single once and build the parser, as a session would
        path = Path(tmp) / "grid.drum"
        path.write_text(score_text(n), encoding="utf-8")
        runs = sorted(run(path) for _ in range(REPEATS))
    total, assembling, notes, cut = runs[len(runs) // 2]
    print(f"{notes} notes, {cut} tails cut (16th-note singles at 100 bpm)")
    print(f"parse->assemble {total:.3f} s ({1e6 * total / notes:.1f} us/note), no target")
    print(f"  of which assemble {assembling:.3f} s ({1e6 * assembling / notes:.1f} us/note)")


if __name__ == "__main__":
    main()
