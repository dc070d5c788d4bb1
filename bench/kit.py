"""Kit benchmark: a 10-minute, 6,000-hit groove on three arms, compiled and rendered.

    .venv/bin/python bench/kit.py [--bars 375]

The score (generated: hi-hat eighths by R, sixteenth offbeats on
snare and tom by L, quarter-note kicks by K: 20 hits per 2 s bar at 120 bpm)
is compiled per arm (parse → stick → realize →
assemble → verify, warm stroke cache) and its kit audio (every drum in its
own voice, 44.1 kHz) written to a temporary WAV.  Target on the project
machine: compile + audio ≤ 1.5 s.  Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from drumc.compiler import compile_score
from drumc.ensemble import KitCompilation
from drumc.render import load_all

TARGET_S = 1.5
BAR = """\
  i 0/2b tap R on=hihat
  i 1/2b tap R on=hihat
  i 2/2b tap R on=hihat
  i 3/2b tap R on=hihat
  i 4/2b tap R on=hihat
  i 5/2b tap R on=hihat
  i 6/2b tap R on=hihat
  i 7/2b tap R on=hihat
  i 1/4b tap L on=tom_hi
  i 3/4b tap L on=snare
  i 5/4b tap L on=tom_hi
  i 7/4b tap L on=snare
  i 9/4b tap L on=tom_hi
  i 11/4b tap L on=snare
  i 13/4b tap L on=tom_hi
  i 15/4b tap L on=snare
  i 0b single K
  i 1b single K
  i 2b single K
  i 3b single K
"""


def score(bars: int) -> str:
    return f'orchestra "kit"\ntempo 120\nrepeat {bars} 1:1 every=4b {{\n{BAR}}}\n'


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bars", type=int, default=300)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "groove.drum"
        path.write_text(score(args.bars))
        compile_score(path)  # fill the stroke cache: the figure below is warm
        t0 = time.perf_counter()
        compilation = compile_score(path)
        t1 = time.perf_counter()
        assert isinstance(compilation, KitCompilation)
        audio = load_all()["audio"]
        cpu = time.process_time()
        audio.write(
            compilation.stream, str(Path(folder) / "groove.wav"), {"kit": compilation.program.kit}
        )
        t2 = time.perf_counter()
        cpu = time.process_time() - cpu
    hits, minutes = len(compilation.stream.onsets), compilation.stream.duration / 60
    print(f"kit groove: {minutes:.1f} min, {hits} hits on {len(compilation.arms)} arms")
    print(f"compile (warm cache): {t1 - t0:.2f} s")
    print(f"kit audio (44.1 kHz): {t2 - t1:.2f} s ({cpu:.2f} s of CPU on its two threads)")
    print(f"compile + audio: {t2 - t0:.2f} s (target <= {TARGET_S} s)")


if __name__ == "__main__":
    main()
