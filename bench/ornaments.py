"""Ornaments benchmark: what designing ornaments at the note adds to a 10k-note score.

The score is a bar of flam, drag, double and buzz on the quarters at 100 bpm,
each asking for its own targets (spacing=, grace=, bounces=, over=), repeated
under four-bar hairpins pp -> f and back (the main hits' levels); the
baseline is the same notes without targets or dynamics.  The solve stage,
where the designs happen, is timed alone on the placed score: cold (every
design solved and checked by the engine), then warm (the designs memoized
on disk).  The issue's target for solving dynamics on 10k notes once cached
(<= 0.5 s) is the one this is held to.  Prints each figure against its target.

    .venv/bin/python bench/ornaments.py [--notes 10000]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from drumc.lang.parser import parse_score
from drumc.lang.score import resolve_score
from drumc.place import place
from drumc.solve import solve

TARGET_ADDED_S = 0.5  # the solve stage on 10k ornament notes, once cached
BARS_PER_HAIRPIN = 4
REPEATS = 3  # warm runs; the median is reported
BAR = (
    "i 0  flam spacing=30ms grace=pp",
    "i 1b drag spacing=20ms",
    "i 2b double spacing=60ms",
    "i 3b buzz bounces=9 over=1/4b",
)


def score_text(notes: int, targets: bool) -> str:
    bars = -(-notes // len(BAR))
    lines = ["origin 0.5s", "tempo 100", "meter 4/4", "anchor impact"]
    if targets:
        for i, bar in enumerate(range(1, bars + 1, BARS_PER_HAIRPIN)):
            a, b = ("pp", "f") if i % 2 == 0 else ("f", "pp")
            lines.append(f"dynamics {bar}:1 {a} -> {b} until {bar + BARS_PER_HAIRPIN}:1")
    lines.append(f"repeat {bars} 1:1 every=4b {{")
    lines += ["  " + (line if targets else " ".join(line.split()[:3])) for line in BAR]
    lines.append("}")
    return "\n".join(lines) + "\n"


def solve_stage(path: Path) -> tuple[float, float, int]:
    """Wall and CPU seconds of the solve stage alone on the placed score, and the strokes
    it used (the CPU time is the steadier figure on a shared machine)."""
    placed = place(resolve_score(parse_score(path.read_text(encoding="utf-8"), str(path))))
    start, cpu = time.perf_counter(), time.process_time()
    solved = solve(placed)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return wall, cpu, len({id(n.spec) for n in solved.notes})


def median(values: list[float]) -> float:
    return sorted(values)[len(values) // 2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--notes", type=int, default=10_000)
    n = parser.parse_args().notes
    os.environ.setdefault("DRUMC_CACHE_DIR", tempfile.mkdtemp(prefix="drumc-bench-cache-"))
    with tempfile.TemporaryDirectory() as tmp:
        plain, asked = Path(tmp) / "plain.drum", Path(tmp) / "ornaments.drum"
        plain.write_text(score_text(n, False), encoding="utf-8")
        asked.write_text(score_text(n, True), encoding="utf-8")
        cold, _, designs = solve_stage(asked)
        base = median([solve_stage(plain)[0] for _ in range(REPEATS)])
        runs = [solve_stage(asked) for _ in range(REPEATS)]
    warm, cpu = median([r[0] for r in runs]), median([r[1] for r in runs])
    added = warm - base
    verdict = "ok" if added <= TARGET_ADDED_S else "MISSED"
    print(f"{n} ornament notes, {designs} distinct designed strokes")
    print(f"solve stage, cold (designing every stroke): {cold:.2f} s")
    print(f"solve stage, warm: {base:.3f} s without targets, {warm:.3f} s with ({cpu:.3f} s CPU)")
    target = f"target <= {TARGET_ADDED_S} s"
    print(f"added by ornament targets, warm: {added:.3f} s ({target}): {verdict}")


if __name__ == "__main__":
    main()
