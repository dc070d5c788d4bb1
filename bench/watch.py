"""Watch-mode benchmark: from a one-note edit of Alive to its outputs renamed into place.

    .venv/bin/python bench/watch.py [--edits 6] [--score scores/alive.drum]

Starts the real ``drumc build SCORE -o DIR --watch`` on a copy of the score,
waits for its first build, then saves a one-note edit (the dur of the note at
9:1, alternately 1.75b and 1.7b) ``--edits`` times.  Each build appends its
timings to the file named by DRUMC_WATCH_TRACE (wall-clock marks, so this
script can measure from the moment it saved the file).  Printed per edit and
as the median:

- save → outputs: from the save to the last of the outputs but the plot, the
  ROS 2 bag and the manifest renamed into place (target <= 300 ms);
- save → complete set: to the manifest renamed into place after the .mat,
  the plot and the bag (no target; those are published second, see
  docs/compiler.md "Watch mode");
- CPU → outputs: the CPU time the build process spent (all its threads) from
  the build starting to the first set in place.  On a loaded machine the
  wall-clock figures grow with the load; this one barely does, and on an
  idle 2-core machine the first set cannot take much less than half of it;
- the split: event detection (save → the build starting), then each stage,
  then each renderer's own wall-clock time (renderers run concurrently, so
  these overlap and include waiting for a core).

The load average is printed before and after: compare figures only at
similar loads.  Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ALIVE = ROOT / "scores" / "alive.drum"
EDIT = ("i 9:1      l2h_mp dur=1.75b", "i 9:1      l2h_mp dur=1.7b")
TARGET_MS = 300


def wait_lines(trace: Path, count: int, timeout: float = 120) -> list[dict]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if trace.exists():
            lines = trace.read_text().splitlines()
            if len(lines) >= count:
                return [json.loads(line) for line in lines]
        time.sleep(0.01)
    raise SystemExit(f"bench/watch.py: no build {count} within {timeout} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--edits", type=int, default=6)
    parser.add_argument("--score", type=Path, default=ALIVE)
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        score = folder / args.score.name
        text = args.score.read_text()
        if EDIT[0] not in text:
            raise SystemExit(f"bench/watch.py: {args.score} has no line {EDIT[0]!r} to edit")
        score.write_text(text)
        trace = folder / "trace.jsonl"
        env = {**os.environ, "DRUMC_WATCH_TRACE": str(trace)}
        command = [
            sys.executable,
            "-m",
            "drumc.cli",
            "build",
            str(score),
            "-o",
            str(folder / "out"),
        ]
        process = subprocess.Popen(
            command + ["--watch"],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            wait_lines(trace, 1)
            time.sleep(1.0)  # the watcher is up well before this
            rows = []
            for i in range(args.edits):
                old, new = EDIT if i % 2 == 0 else EDIT[::-1]
                text = text.replace(old, new)
                saved = time.time()
                tmp_file = score.with_suffix(".swp")
                tmp_file.write_text(text)
                os.replace(tmp_file, score)  # a save as editors do it
                build = wait_lines(trace, i + 2)[-1]
                rows.append(report(i + 1, saved, build))
                time.sleep(0.5)
        finally:
            process.terminate()
            process.wait(timeout=30)
    summary(rows)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


def report(n: int, saved: float, build: dict) -> dict:
    at, split = build["at"], build["split"]
    started = at["parse-place"] - split["parse-place"]
    row = {
        "outputs": 1000 * (at["publish"] - saved),
        "complete": 1000 * (max(at.values()) - saved),
        "cpu → outputs": 1000 * build["cpu"]["publish"],
        "detect": 1000 * (started - saved),
        **{stage: 1000 * s for stage, s in split.items()},
        **{f"render {name}": 1000 * s for name, s in build["renderers"].items()},
    }
    print(
        f"edit {n}: save → outputs {row['outputs']:.0f} ms, complete set {row['complete']:.0f} ms, "
        f"CPU → outputs {row['cpu → outputs']:.0f} ms ({len(build['written'])} files rewritten)"
    )
    return row


def summary(rows: list[dict]) -> None:
    median = {key: statistics.median(r[key] for r in rows) for key in rows[0]}
    verdict = "met" if median["outputs"] <= TARGET_MS else "MISSED"
    print(
        f"\nmedian save → outputs renamed into place: {median['outputs']:.0f} ms "
        f"(target <= {TARGET_MS} ms: {verdict})"
    )
    print(f"median save → complete set (.mat, plot, bag, manifest): {median['complete']:.0f} ms")
    print(f"median CPU time → outputs (all threads): {median['cpu → outputs']:.0f} ms")
    print("median split:")
    for key, value in median.items():
        if key not in ("outputs", "complete", "cpu → outputs"):
            print(f"  {key:<24} {value:7.1f} ms")


if __name__ == "__main__":
    main()
