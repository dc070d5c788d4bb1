"""Floors of the two missed targets: what the required libraries alone take.

    .venv/bin/python bench/floors.py [--runs 3] [--bars 160]

Two targets are still missed on the project's 2-core machine: Alive built cold
with every output in <= 1.5 s (issue 15, ``bench/coldstart.py``) and the
3,040-hit groove imported and built in <= 5 s (issue 12, ``bench/import.py``).
This script splits each into what the libraries drumc must use spend and what
drumc spends itself, and prints the fastest the libraries' share alone allows:

- **imports**: each process of the benchmark (Alive: one ``drumc build``; the
  groove: ``drumc import``, then ``drumc build``) is run once to list the
  modules from site-packages it loads, in the order loaded; a fresh interpreter
  then imports exactly those (CPU, user + system, less ``python -c pass``).
- **work**: the same commands, each in a process that has imported those modules
  first, every job in turn in that process (``drumc.forks.cores`` set to 1), an
  empty cache: the commands' CPU unprofiled, and the share of their profiled
  time spent inside libraries.  Time in the standard library and in C functions
  goes to whoever called it, drumc or a library (caller by caller, as cProfile
  records them); what cannot be told (recursion, a top-level call) counts as
  drumc's, so the share is if anything too small.
- **output bytes**: the files the benchmark writes, each written again to a new
  file beside it and hashed with sha256 (what every build does with them: the
  manifest records each file's sha256), CPU in this process.  That part of
  drumc's own work no formatting can avoid.
- **floor** = (imports + library work + output bytes) / cores: no build that
  writes these files with these libraries can be faster on this machine, even
  if the rest of drumc's own work took no time and every core were busy from
  start to end.  What the target leaves for that rest is printed beside what it
  takes now.

Each figure is the best of ``--runs``.  Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import cProfile
import hashlib
import importlib.util
import json
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ALIVE = ROOT / "scores" / "alive.drum"
COLD_TARGET_S = 1.5  # issue 15, point 4
IMPORT_TARGET_S = 5.0  # issue 12, benchmarks


def _library(path: str) -> bool:
    """Whether ``path`` is a library's code: installed, and not drumc's own (which a
    non-editable install puts in site-packages too)."""
    installed = "site-packages" in path or "dist-packages" in path
    return installed and f"{os.sep}drumc{os.sep}" not in path


# ---------------------------------------------------------------- in a child process


def child(mode: str, preload: list[str], argv: list[str]) -> dict:
    """Run one drumc command here (``mode``: "modules", "work" or "profile")."""
    for name in preload:
        _try_import(name)
    from drumc import cli, forks

    forks.cores = lambda: 1  # every job (and every import) in this process, where it is seen
    before = set(sys.modules)
    profile = cProfile.Profile() if mode == "profile" else None
    start = time.process_time()
    if profile:
        profile.enable()
    code = cli.main(argv)
    if profile:
        profile.disable()
    cpu = time.process_time() - start
    if code:
        raise SystemExit(f"drumc {' '.join(argv)} exited with {code}")
    loaded = [
        name
        for name, module in sys.modules.items()
        if name not in before and _library(getattr(module, "__file__", None) or "")
    ]
    return {"cpu": cpu, "modules": loaded, "share": library_share(profile) if profile else None}


def _try_import(name: str) -> None:
    try:
        importlib.import_module(name)
    except Exception:  # noqa: BLE001  # a module only its parent can load: loaded with it
        pass


def library_share(profile: cProfile.Profile) -> float:
    """The share of ``profile``'s time spent in library code (see the module docstring)."""
    stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]
    owners: dict[tuple, float] = {}  # function → the share of its time that is a library's

    def owner(func: tuple, seen: frozenset) -> float:
        path = func[0]
        if f"{os.sep}drumc{os.sep}" in path:
            return 0.0
        if _library(path):
            return 1.0
        if func in owners:
            return owners[func]
        callers = stats[func][4]
        total = sum(edge[2] for edge in callers.values())
        if func in seen or not callers or total <= 0:
            return 0.0  # cannot be told: drumc's (the floor stays a floor)
        share = sum(edge[2] * owner(c, seen | {func}) for c, edge in callers.items()) / total
        owners[func] = share
        return share

    spent = sum(entry[2] for entry in stats.values())
    in_libraries = sum(entry[2] * owner(func, frozenset()) for func, entry in stats.items())
    return in_libraries / spent if spent else 0.0


# ---------------------------------------------------------------- in this process


def _in_child(mode: str, preload: list[str], argv: list[str], env: dict) -> dict:
    code = (
        "import json, sys; sys.path.insert(0, sys.argv[1]); import floors; "
        "print(json.dumps(floors.child(sys.argv[2], json.loads(sys.argv[3]), sys.argv[4:])))"
    )
    args = [sys.executable, "-c", code, str(Path(__file__).parent), mode, json.dumps(preload)]
    done = subprocess.run(
        [*args, *argv], env=env, capture_output=True, text=True, cwd=ROOT, check=False
    )
    if done.returncode:
        raise SystemExit(f"drumc {' '.join(argv)} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _process_cpu(args: list[str]) -> float:
    child_process = subprocess.Popen(args, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(child_process.pid, 0)
    if os.waitstatus_to_exitcode(status):
        raise SystemExit(f"{' '.join(args)} failed")
    return usage.ru_utime + usage.ru_stime


def import_cpu(modules: list[str], runs: int) -> float:
    """CPU of a fresh interpreter importing ``modules`` in order, less the bare interpreter's."""
    bare = min(_process_cpu([sys.executable, "-c", "pass"]) for _ in range(runs))
    code = (
        "import importlib, sys\nfor m in sys.argv[1:]:\n"
        "    try: importlib.import_module(m)\n    except Exception: pass"
    )
    full = min(_process_cpu([sys.executable, "-c", code, *modules]) for _ in range(runs))
    return max(0.0, full - bare)


def output_bytes(folder: str, runs: int) -> tuple[int, float]:
    """(bytes, CPU s) of writing each file in ``folder`` again beside it and hashing it."""
    files = [entry.path for entry in os.scandir(folder) if entry.is_file()]
    size = sum(os.path.getsize(f) for f in files)
    best = float("inf")
    for _ in range(runs):
        spent = 0.0
        for file in files:
            with open(file, "rb") as handle:
                data = handle.read()
            start = time.process_time()
            with open(file + ".again", "wb") as handle:
                handle.write(data)
            hashlib.sha256(data).hexdigest()
            spent += time.process_time() - start
            os.unlink(file + ".again")
        best = min(best, spent)
    return size, best


def measure(label: str, steps: list[list[str]], target: float, runs: int) -> None:
    """Floors of a benchmark whose processes run the drumc commands ``steps`` in turn,
    each with ``{out}`` replaced by the run's folder (its cache a new folder in it)."""

    def run(mode: str, preloads: list[list[str]], written: list | None = None) -> list[dict]:
        """The children's reports; ``written``: gets the output bytes' (size, CPU)."""
        with tempfile.TemporaryDirectory() as folder:
            env = {**os.environ, "DRUMC_CACHE_DIR": os.path.join(folder, "cache")}
            out = []
            for step, preload in zip(steps, preloads, strict=True):
                argv = [a.replace("{out}", folder) for a in step]
                out.append(_in_child(mode, preload, argv, env))
            if written is not None:
                written.append(output_bytes(folder, runs))
            return out

    written: list[tuple[int, float]] = []
    listed = run("modules", [[] for _ in steps], written)
    modules = [r["modules"] for r in listed]
    imports = sum(import_cpu(m, runs) for m in modules)
    work = [
        min(r["cpu"] for r in group)
        for group in zip(*(run("work", modules) for _ in range(runs)), strict=True)
    ]
    shares = [r["share"] for r in run("profile", modules)]
    library_work = sum(w * s for w, s in zip(work, shares, strict=True))
    size, io = written[0]
    own = sum(work) - library_work - io
    cores = (
        len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    )
    floor = (imports + library_work + io) / cores
    left = target - floor
    print(f"{label}:")
    count = sum(len(m) for m in modules)
    print(f"  libraries' imports {imports:6.2f} s CPU  ({count} modules, fresh interpreters)")
    for step, w, s in zip(steps, work, shares, strict=True):
        print(f"  drumc {step[0]:<7} work {w:6.2f} s CPU, {100 * s:4.1f} % of it inside libraries")
    print(f"  libraries' work    {library_work:6.2f} s CPU")
    print(f"  output bytes       {io:6.2f} s CPU  ({size / 1e6:.0f} MB written and hashed)")
    print(f"  drumc's own rest   {own:6.2f} s CPU")
    print(
        f"  floor: (imports + libraries' work + output bytes) / {cores} cores = {floor:.2f} s "
        f"wall, target {target:.2f} s: "
        + (
            f"leaves {left:.2f} s wall ({cores * left:.2f} s CPU) for the rest of drumc's "
            f"work, {own:.2f} s CPU now, and its processes' start-up"
            if left > 0
            else "below the floor"
        )
    )


def _groove(folder: Path, bars: int) -> Path:
    spec = importlib.util.spec_from_file_location(
        "drumc_bench_import", ROOT / "bench" / "import.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    path = folder / "groove.mid"
    module.write_midi(path, bars)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument(
        "--bars", type=int, default=160, help="bars of the groove (bench/import.py)"
    )
    args = parser.parse_args()
    measure(
        "Alive, empty cache, every output (issue 15)",
        [["build", str(ALIVE), "-o", "{out}"]],
        COLD_TARGET_S,
        args.runs,
    )
    with tempfile.TemporaryDirectory() as folder:
        midi = _groove(Path(folder), args.bars)
        measure(
            "groove import + build, empty cache, every output (issue 12)",
            [
                ["import", str(midi), "-o", "{out}/groove.drum"],
                ["build", "{out}/groove.drum", "-o", "{out}"],
            ],
            IMPORT_TARGET_S,
            args.runs,
        )


if __name__ == "__main__":
    main()
