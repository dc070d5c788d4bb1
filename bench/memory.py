"""Flat memory: peak resident memory of ``drumc build`` for a 1-hour and a 4-hour score.

    .venv/bin/python bench/memory.py [--hours 1 4] [--only LIST]

Generates the scores of ``bench/render.py`` (singles and multiple-bounce
strokes at 72 bpm; the longest a score may be is 4 h, ``limits.MAX_DURATION_S``),
warms the stroke cache once, then runs each build in a fresh process and reads
that child's peak resident set (``ru_maxrss`` of the waited-for child).  Also
measured: ``drumc check`` (compile and verify only), ``--only angles``, and the
imports alone, so the baseline can be told apart from what grows with the
piece.  Targets (issue 15): the 4-hour build with every output <= 250 MB and
<= 1.25 x the 1-hour build.  Figures are printed, never asserted; the 4-hour
build takes minutes on the project's 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from render import generated_score  # noqa: E402

TARGET_MB = 250.0
TARGET_RATIO = 1.25


def run(args: list[str], env: dict) -> tuple[float, float]:
    """(seconds, peak MB) of one child process; exits with its stderr if it fails."""
    with tempfile.TemporaryFile("w+") as errors:
        start = time.perf_counter()
        child = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=errors)
        _, status, usage = os.wait4(child.pid, 0)  # this child's own rusage
        elapsed = time.perf_counter() - start
        if os.waitstatus_to_exitcode(status):
            errors.seek(0)
            raise SystemExit(f"{' '.join(args)} failed:\n{errors.read()}")
    return elapsed, usage.ru_maxrss / 1024  # Linux: KiB


def drumc(*args: str) -> list[str]:
    return [sys.executable, "-m", "drumc.cli", *args]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, nargs="+", default=[1.0, 4.0])
    parser.add_argument("--only", help="outputs of the build (default: every output)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as work:
        env = dict(os.environ, DRUMC_CACHE_DIR=str(Path(work) / "cache"))
        seconds, peak = run([sys.executable, "-c", "import drumc.cli, drumc.compiler"], env)
        print(f"imports of drumc build and the compiler alone: peak {peak:.0f} MB")
        warm = Path(work) / "warm.drum"
        warm.write_text(generated_score(1.0), encoding="utf-8")
        run(drumc("check", str(warm)), env)  # simulate the strokes once: builds read the cache
        peaks = {}
        for hours in args.hours:
            # Just under the limit: 4 h of bars plus the last note's tail would pass it.
            minutes = min(hours * 60, 239.0)
            score = Path(work) / f"generated_{hours:g}h.drum"
            score.write_text(generated_score(minutes), encoding="utf-8")
            out = Path(work) / f"out_{hours:g}h"
            print(f"\n{hours:g}-hour score ({minutes:g} min of 4/4 at 72 bpm):")
            seconds, peak = run(drumc("check", str(score)), env)
            print(f"  drumc check                 {seconds:7.1f} s  peak {peak:5.0f} MB")
            seconds, peak = run(drumc("build", str(score), "-o", str(out), "--only", "angles"), env)
            print(f"  drumc build --only angles   {seconds:7.1f} s  peak {peak:5.0f} MB")
            only = ["--only", args.only] if args.only else []
            seconds, peak = run(drumc("build", str(score), "-o", str(out), *only), env)
            size = sum(f.stat().st_size for f in out.iterdir()) / 1e6
            what = args.only or "every output"
            line = f"  drumc build, {what:<14} {seconds:7.1f} s  peak {peak:5.0f} MB"
            print(f"{line}  ({size:.0f} MB written)")
            peaks[hours] = peak
            for f in out.iterdir():
                f.unlink()
        if len(peaks) >= 2:
            short, long = peaks[min(peaks)], peaks[max(peaks)]
            ratio = long / short
            print(
                f"\nlongest build peak {long:.0f} MB (target <= {TARGET_MB:g}): "
                f"{'met' if long <= TARGET_MB else 'MISSED'}; ratio {ratio:.2f} to the "
                f"{min(peaks):g}-hour build (target <= {TARGET_RATIO}): "
                f"{'met' if ratio <= TARGET_RATIO else 'MISSED'}"
            )


if __name__ == "__main__":
    main()
