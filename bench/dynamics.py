"""Dynamics benchmark: what solving the dynamics adds to a 10k-note score, once cached.

The score is 8ths of a squeezed ``single`` at 120 bpm under four-bar hairpins
(pp → f, then f → pp, over the whole piece) with an accent on every downbeat;
the baseline is the same notes without the ``dynamics`` lines and accents.
Both are compiled parse → assemble with the stroke and solution caches warm
(a first, cold run fills them and is reported too).  Prints each figure
against its target.

    .venv/bin/python bench/dynamics.py [--notes 10000]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from drumc.assemble import assemble
from drumc.frontend import load_program
from drumc.lang.parser import parse_score
from drumc.lang.score import resolve_score
from drumc.place import place
from drumc.realize import realize
from drumc.solve import solve

TARGET_ADDED_S = 0.5  # solving dynamics for 10k notes, once cached
BARS_PER_HAIRPIN = 4
REPEATS = 3  # warm runs; the median is reported


def score_text(notes: int, dynamics: bool) -> str:
    bars = -(-notes // 8)
    accent = " accent" if dynamics else ""
    lines = ["origin 0.5s", "tempo 120", "meter 4/4", "anchor impact"]
    if dynamics:
        for i, bar in enumerate(range(1, bars + 1, BARS_PER_HAIRPIN)):
            a, b = ("pp", "f") if i % 2 == 0 else ("f", "pp")
            lines.append(f"dynamics {bar}:1 {a} -> {b} until {bar + BARS_PER_HAIRPIN}:1")
    lines.append(f"repeat {bars} 1:1 every=4b {{")
    for k in range(8):
        lines.append(f"  i {k}/2b single dur=1/4b{accent if k == 0 else ''}")
    lines.append("}")
    return "\n".join(lines) + "\n"


def timed(fn, *args):
    start = time.perf_counter()
    value = fn(*args)
    return value, time.perf_counter() - start


def compile_once(path: Path) -> float:
    """Seconds from the score file to the assembled stream."""
    start = time.perf_counter()
    program = load_program(path)
    assemble(realize(program), program)
    return time.perf_counter() - start


def solve_stage(path: Path) -> tuple[float, int]:
    """Seconds of the solve stage alone on the placed score, and the solutions it used."""
    text = path.read_text(encoding="utf-8")
    placed = place(resolve_score(parse_score(text, str(path))))
    solved, seconds = timed(solve, placed)
    return seconds, len({id(n.spec) for n in solved.notes})


def median(values: list[float]) -> float:
    return sorted(values)[len(values) // 2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--notes", type=int, default=10_000)
    n = parser.parse_args().notes
    os.environ.setdefault("DRUMC_CACHE_DIR", tempfile.mkdtemp(prefix="drumc-bench-cache-"))
    with tempfile.TemporaryDirectory() as tmp:
        plain, loud = Path(tmp) / "plain.drum", Path(tmp) / "dynamics.drum"
        plain.write_text(score_text(n, False), encoding="utf-8")
        loud.write_text(score_text(n, True), encoding="utf-8")
        cold = compile_once(loud)
        compile_once(plain)
        base = median([compile_once(plain) for _ in range(REPEATS)])
        with_dyn = median([compile_once(loud) for _ in range(REPEATS)])
        stage = [solve_stage(loud) for _ in range(REPEATS)]
    seconds, solutions = median([s for s, _ in stage]), stage[0][1]
    added = with_dyn - base
    verdict = "ok" if added <= TARGET_ADDED_S else "MISSED"
    print(f"{n} notes, {solutions} distinct solved strokes")
    print(f"cold compile with dynamics (solving, simulating): {cold:.2f} s")
    print(f"warm compile parse -> assemble: {base:.3f} s without, {with_dyn:.3f} s with dynamics")
    print(f"solve stage alone, warm: {seconds:.3f} s")
    print(f"added by dynamics, warm: {added:.3f} s (target <= {TARGET_ADDED_S} s): {verdict}")


if __name__ == "__main__":
    main()
