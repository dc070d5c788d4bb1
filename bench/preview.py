"""Preview benchmark: how many times faster than real time the closed loop runs.

    .venv/bin/python bench/preview.py [--score scores/alive.drum] [--repeat 5]

Compiles the score once, then times (best of ``--repeat``) the per-tick loop
alone, a whole ``preview()`` (loop, matching and figures), the same with
feedforward, and with lead compensation (two runs).  Target on the project
machine (2 cores): the preview of Alive >= 100x real time, i.e. its loop
within 1.35 s.  Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ALIVE = ROOT / "scores" / "alive.drum"
TARGET = 100.0  # x real time


def best(repeat: int, run) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--score", type=Path, default=ALIVE)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    from drumc.compiler import compile_file_full
    from drumc.preview import arm_for, default_plant, preview, simulate, stick_of

    compilation = compile_file_full(args.score)
    stream = compilation.stream
    plant = default_plant()
    stick, restitution = stick_of(compilation)
    arm = arm_for(plant, stick, stream.head, restitution)
    seconds = len(stream.angles) / stream.rate
    ticks = round(seconds * plant.rate)
    print(f"{args.score.name}: {seconds:.1f} s of music, {ticks} loop ticks at {plant.rate:g} Hz")
    cases = {
        "loop alone": lambda: simulate(stream.angles, plant, arm),
        "preview": lambda: preview(compilation, plant, arm=arm),
        "preview, feedforward": lambda: preview(compilation, replace(plant, feedforward=True)),
        "preview, lead (2 runs)": lambda: preview(compilation, plant, lead=True),
    }
    print(f"  {'case':<24}{'seconds':>9}{'us/tick':>9}{'x real time':>13}  target >= {TARGET:g}x")
    for name, run in cases.items():
        s = best(args.repeat, run)
        verdict = "ok" if seconds / s >= TARGET else "BELOW TARGET"
        print(f"  {name:<24}{s:>9.3f}{s / ticks * 1e6:>9.2f}{seconds / s:>13.0f}  {verdict}")


if __name__ == "__main__":
    main()
