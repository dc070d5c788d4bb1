"""Render benchmarks: seconds per output, audio realtime factor, peak memory.

    .venv/bin/python bench/render.py [--minutes 60] [--score scores/alive.drum]

For the showcase score (if present) and for a generated score of ``--minutes``
minutes it prints the compile time and, per output, the render time and the
peak resident memory of a fresh process that compiles the score and writes
only that output (ru_maxrss of the child).  Alive is also built end to end by
the real ``drumc build`` with an empty stroke cache ("cold"), and so is the
generated score (its peak memory with every output at once).  Targets on the
project machine: Alive end to end <= 3 s cold; audio >= 500x realtime; every
60-minute render under 400 MB peak.  Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ALIVE = ROOT / "scores" / "alive.drum"
# One 4/4 bar of the generated score, cycling dynamics so every family is used.
BAR = (
    "i {bar}:1 single",
    "i {bar}:2 single stretch=0.8",
    "i {bar}:3 {family}_{level} dur=2b",
)
FAMILIES = ("gravity", "l2h", "h2l")
LEVELS = ("pp", "p", "mp", "mf", "f")


def generated_score(minutes: float, bpm: float = 72.0) -> str:
    """A 4/4 score at ``bpm`` lasting about ``minutes``: singles and multiple-bounce strokes."""
    bars = max(1, round(minutes * bpm / 4))
    lines = ['orchestra "rdp"', f"tempo {bpm:g}", "meter 4/4"]
    for bar in range(1, bars + 1):
        family = FAMILIES[bar % len(FAMILIES)]
        level = LEVELS[(bar // len(FAMILIES)) % len(LEVELS)]
        lines += [line.format(bar=bar, family=family, level=level) for line in BAR]
    return "\n".join(lines) + "\n"


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


def child(score: str, output: str | None) -> dict:
    """Compile ``score`` and write one output (or none); times and peak memory as a dict."""
    from drumc.compiler import compile_file
    from drumc.render import load_all
    from drumc.render.publish import write_all

    start = time.perf_counter()
    stream = compile_file(score)
    figures = {
        "compile_s": time.perf_counter() - start,
        "duration_s": stream.duration,
        "impacts": len(stream.onsets),
        "compiled_mb": _peak_mb(),
    }
    if output:
        outputs = load_all()
        with tempfile.TemporaryDirectory() as folder:
            start = time.perf_counter()
            # write_all, not the output's own write: the manifest is written only by it.
            (target,) = write_all(stream, [outputs[output]], Path(folder), "bench", {"seed": 0})
            figures["render_s"] = time.perf_counter() - start
            figures["bytes"] = target.stat().st_size
    figures["peak_mb"] = _peak_mb()
    return figures


def run_child(score: Path, output: str | None, cache: str) -> dict:
    env = dict(os.environ, DRUMC_CACHE_DIR=cache)
    args = [sys.executable, __file__, "--child", str(score), "--output", output or ""]
    done = subprocess.run(args, env=env, capture_output=True, text=True, check=False)
    if done.returncode:
        raise SystemExit(f"benchmark child failed for {output}:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def cold_build(score: Path) -> tuple[float, float]:
    """(seconds, peak MB) of ``drumc build SCORE`` (every output), fresh process, empty cache."""
    with (
        tempfile.TemporaryDirectory() as cache,
        tempfile.TemporaryDirectory() as out,
        tempfile.TemporaryFile("w+") as errors,
    ):
        env = dict(os.environ, DRUMC_CACHE_DIR=cache)
        args = [sys.executable, "-m", "drumc.cli", "build", str(score), "-o", out]
        start = time.perf_counter()
        child = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=errors)
        # wait4 gives this child's own ru_maxrss (RUSAGE_CHILDREN would be the max of all).
        _, status, usage = os.wait4(child.pid, 0)
        elapsed = time.perf_counter() - start
        child.returncode = os.waitstatus_to_exitcode(status)
        if child.returncode:
            errors.seek(0)
            raise SystemExit(f"drumc build failed:\n{errors.read()}")
    return elapsed, usage.ru_maxrss / 1024  # Linux: KiB


def _outputs() -> list[str]:
    from drumc.render import load_all

    return list(load_all())


def report(label: str, score: Path, cache: str) -> None:
    base = run_child(score, None, cache)
    print(f"\n{label}: {base['duration_s']:.1f} s of music, {base['impacts']} impacts")
    print(f"  compile {base['compile_s']:.2f} s, peak {base['peak_mb']:.0f} MB after compiling")
    print(f"  {'output':<12}{'seconds':>9}{'MB file':>10}{'peak MB':>10}  note")
    for name in _outputs():
        f = run_child(score, name, cache)
        note = ""
        if name == "audio":
            note = f"{f['duration_s'] / f['render_s']:.0f}x realtime"
        print(
            f"  {name:<12}{f['render_s']:>9.3f}{f['bytes'] / 1e6:>10.1f}"
            f"{f['peak_mb']:>10.0f}  {note}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0, help="generated score length")
    parser.add_argument("--score", type=Path, default=ALIVE, help="showcase score")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--output", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(args.child, args.output or None)))
        return
    with tempfile.TemporaryDirectory() as cache:
        if args.score.exists():
            seconds, peak = cold_build(args.score)
            print(f"{args.score.name} end to end, cold cache: {seconds:.2f} s, peak {peak:.0f} MB")
            report(args.score.name, args.score, cache)
        else:
            print(f"{args.score} not found: skipping the showcase score")
        with tempfile.TemporaryDirectory() as folder:
            long_score = Path(folder) / f"generated_{args.minutes:g}min.drum"
            long_score.write_text(generated_score(args.minutes), encoding="utf-8")
            report(f"generated {args.minutes:g}-minute score", long_score, cache)
            seconds, peak = cold_build(long_score)
            print(f"  every output in one drumc build, cold: {seconds:.2f} s, peak {peak:.0f} MB")


if __name__ == "__main__":
    main()
