"""Sweep benchmark: single-bar stimuli (a 2 s stroke at 1 kHz, its angle stream and its
audio at 44.1 kHz) rendered by ``drumc sweep`` at -j 1 and -j 2.

Run as ``nice .venv/bin/python bench/sweep.py`` (10,000 points: several minutes of
both cores; ``--points N`` for a smaller run).  Each run starts from an empty
stroke cache and an empty output folder, so both do the same work; the -j 2
folder is then swept again to time a rerun (physics from the cache, unchanged
files kept).  Targets: 10,000 points in under 10 minutes, and -j 2 at least
1.8 times as fast as -j 1.  Each run also prints the CPU time its processes
used and the load average before it: on a shared machine, a -j 2 run that
keeps fewer than two cores busy was held back by other work, not by the
sweep.  The output folders (about 2.7 GB for 10,000 points) are deleted
afterwards.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from drumc.sweep.grid import load_grid
from drumc.sweep.run import run_sweep

GRID = """\
[stroke]
length = 2000

[grid]
theta0 = {{start = -0.2, stop = 0.5, num = 2}}
grip = {{start = 0.0, stop = 150.0, num = 2}}
restitution = {{start = 0.6, stop = 0.9, num = 2}}

[sample]
n = {points}
seed = 1

[render]
stream = true
audio = true
rate = 44100
"""
TARGET_SECONDS = 600.0  # for 10,000 points
TARGET_SPEEDUP = 1.8


def tree_cpu_seconds() -> float:
    """CPU seconds used so far by this process and its live descendants (Linux /proc)."""
    me, total = os.getpid(), 0.0
    tick = os.sysconf("SC_CLK_TCK")
    parents = {}
    stats = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            parents[int(entry.name)] = int(fields[1])
            stats[int(entry.name)] = (int(fields[11]) + int(fields[12])) / tick
    for pid, cpu in stats.items():
        p = pid
        while p in parents and p != me:
            p = parents[p]
        if p == me:
            total += cpu
    return total


def timed_run(grid_path: Path, out: Path, jobs: int) -> float:
    grid = load_grid(grid_path)
    load = os.getloadavg()[0]
    cpu = tree_cpu_seconds()
    start = time.perf_counter()
    summary = run_sweep(grid, out, jobs)
    elapsed = time.perf_counter() - start
    used = tree_cpu_seconds() - cpu
    print(
        f"-j {jobs}: {summary.points} points ({summary.rendered} rendered, {summary.reused} "
        f"reused) in {elapsed:.1f} s, {1e3 * elapsed / summary.points:.1f} ms per point; "
        f"{used:.0f} CPU s = {used / elapsed:.2f} cores busy (load before: {load:.2f})",
        flush=True,
    )
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=10_000, help="points (default 10,000)")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="drumc-sweep-bench-"))
    try:
        grid = work / "grid.toml"
        grid.write_text(GRID.format(points=args.points), encoding="utf-8")
        times = {}
        for jobs in (1, 2):
            # A cold cache for each run (inherited by joblib's worker processes).
            os.environ["DRUMC_CACHE_DIR"] = str(work / f"cache-j{jobs}")
            times[jobs] = timed_run(grid, work / f"out-j{jobs}", jobs)
            if jobs == 2:
                print("rerun, same folder:", end=" ")
                timed_run(grid, work / "out-j2", 2)
            shutil.rmtree(work / f"out-j{jobs}")
        scale = 10_000 / args.points
        best = min(times.values()) * scale
        speedup = times[1] / times[2]
        print(
            f"10,000 points at -j 2: {times[2] * scale:.0f} s "
            f"({'ok' if best < TARGET_SECONDS else 'MISS'}: target < {TARGET_SECONDS:.0f} s"
            + (", extrapolated" if args.points != 10_000 else "")
            + ")"
        )
        print(
            f"speed-up -j 2 over -j 1: {speedup:.2f}x "
            f"({'ok' if speedup >= TARGET_SPEEDUP else 'MISS'}: target >= {TARGET_SPEEDUP}x)"
        )
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
