"""Cold-start benchmark: how long a fresh ``drumc`` process takes.

    .venv/bin/python bench/coldstart.py [--score scores/alive.drum] [--runs 3]
        [--only LIST] [--writers]

Prints, each against its target (issue 15, point 4), the best of ``--runs``
fresh processes:

- ``python -c pass``: the interpreter alone (the floor);
- ``drumc --version``: the interpreter plus drumc's start-up imports;
- ``drumc check SCORE`` with a warm stroke cache;
- ``drumc build SCORE -o DIR`` (every output) with an empty stroke cache, a
  new temporary ``DRUMC_CACHE_DIR`` per run (see ``drumc.cache``): target
  <= 1.5 s.

``--only LIST`` passes ``--only LIST`` to the build (one output's cost is
its build's minus the check's).  ``--writers`` adds, for the score compiled
once in this process, the CPU seconds of each output rendered alone in a
forked child, as ``drumc build`` renders a short piece's outputs: the costs
that ``drumc.render.publish.LONGEST_FIRST`` orders.

Wall-clock seconds and the CPU seconds of the child and its children (user +
system, from wait4) are both printed: on a shared machine the CPU figure is
the steadier, and a wall time can never beat CPU / cores.  The figures are
printed, never asserted.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ALIVE = ROOT / "scores" / "alive.drum"
COLD_BUILD_TARGET_S = 1.5


def timed(args: list[str], env: dict[str, str]) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of one child process; its failure stops the benchmark."""
    start = time.perf_counter()
    child = subprocess.Popen(
        args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    if os.waitstatus_to_exitcode(status):
        raise SystemExit(f"{' '.join(args)} failed:\n{child.stderr.read() if child.stderr else ''}")
    return wall, usage.ru_utime + usage.ru_stime


def best(label: str, runs: int, make_args, target: float | None) -> None:
    figures = []
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
            args, env = make_args(cache, out)
            figures.append(timed(args, env))
    wall = min(w for w, _ in figures)
    cpu = min(c for _, c in figures)  # the child's and its children's (a build forks)
    goal = f"target <= {target:.2f} s ({'met' if wall <= target else 'missed'})" if target else ""
    print(f"{label:<44} {wall:6.2f} s wall {cpu:6.2f} s CPU  {goal}")


def writers(score: Path, runs: int) -> None:
    """CPU seconds of each output rendered alone in a forked child (warm cache)."""
    from drumc.compiler import compile_file_full
    from drumc.render import load_all

    compilation = compile_file_full(score)
    options = {"seed": 0, "audio_rate": 44100, "program": compilation.program}
    total = 0.0
    with tempfile.TemporaryDirectory() as out:
        for r in load_all().values():
            if r.last:
                continue
            cpu = min(_forked_cpu(r, compilation.stream, Path(out), options) for _ in range(runs))
            total += cpu
            print(f"  {r.name:<12} {cpu:5.2f} s CPU in a forked child")
    floor = f"/{os.cpu_count()} cores: the writers' floor"
    print(f"  {'every output':<12} {total:5.2f} s CPU ({floor})")


def _forked_cpu(r, stream, out: Path, options: dict) -> float:
    pid = os.fork()
    if not pid:
        status = 1
        try:
            r.write(stream, str(out / f"x{r.suffix}"), dict(options))
            status = 0
        finally:
            os._exit(status)
    _, status, usage = os.wait4(pid, 0)
    if os.waitstatus_to_exitcode(status):
        raise SystemExit(f"rendering {r.name} failed")
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--score", type=Path, default=ALIVE)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--only", metavar="LIST", help="outputs to build (default: all)")
    parser.add_argument("--writers", action="store_true", help="also time each output alone")
    args = parser.parse_args()
    drumc = [sys.executable, "-m", "drumc.cli"]
    warm = tempfile.mkdtemp(prefix="drumc-coldstart-warm-")
    base = dict(os.environ)

    def env(cache: str) -> dict[str, str]:
        return dict(base, DRUMC_CACHE_DIR=cache)

    score = str(args.score)
    subprocess.run([*drumc, "check", score], env=env(warm), capture_output=True, check=True)
    best("python -c pass", args.runs, lambda c, o: ([sys.executable, "-c", "pass"], base), None)
    best("drumc --version", args.runs, lambda c, o: ([*drumc, "--version"], base), None)
    best(
        f"drumc check {args.score.name} (warm cache)",
        args.runs,
        lambda c, o: ([*drumc, "check", score], env(warm)),
        None,
    )
    only = ["--only", args.only] if args.only else []
    best(
        f"drumc build {args.score.name} (empty cache, {args.only or 'all'})",
        args.runs,
        lambda c, o: ([*drumc, "build", score, "-o", o, *only], env(c)),
        COLD_BUILD_TARGET_S,
    )
    if args.only:
        best(
            f"drumc build {args.score.name} (warm cache, {args.only})",
            args.runs,
            lambda c, o: ([*drumc, "build", score, "-o", o, *only], env(warm)),
            None,
        )
    if args.writers:
        os.environ["DRUMC_CACHE_DIR"] = warm
        print("outputs, each alone (warm cache):")
        writers(args.score, args.runs)


if __name__ == "__main__":
    main()
