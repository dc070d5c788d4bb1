"""Front-end benchmark: ``drumc check`` of large scores against Csound's score pass.

    .venv/bin/python bench/frontend.py [--sizes 10000,50000,100000] [--runs 3]

For each size it generates the note material of ``bench/compile.py`` (every
transform; most notes need a preparation) and times a fresh ``drumc check``
process with the stroke cache warm, then, in-process, each stage from parse to
assemble, so that the time per note shows whether the compile grows linearly.

Csound's figure is the same number of notes at the same times (the placed
score's starts and lengths), read, sorted and performed with an empty
instrument at the controller's rate (``sr = 1000``, ``ksmps = 1``, no audio
out): ``csound -n -d -m0``.  Issue 15's target is ``drumc check`` of 100k
notes within 5x of Csound in the same run.  Without a ``csound`` on the PATH
(``apt-get install csound``) the issue's measured 0.63 s stands in.

Wall-clock and CPU seconds (user + system of the child) are printed; on a
shared machine the CPU figure is the steadier.  Each figure is the best of
``--runs`` fresh processes, drumc's and Csound's alike: on the project's
machine one run of either can be a fifth slower than the next.  Nothing is
asserted.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from compile import score_text  # noqa: E402  # the bench folder's own material

from drumc.assemble import assemble  # noqa: E402
from drumc.lang import ast  # noqa: E402
from drumc.lang.fastpath import own  # noqa: E402
from drumc.lang.parser import parse_score  # noqa: E402
from drumc.lang.score import resolve_score_collecting  # noqa: E402
from drumc.place import place  # noqa: E402
from drumc.realize import realize  # noqa: E402
from drumc.sources import gc_paused  # noqa: E402

TARGET_RATIO = 5.0
ISSUE_CSOUND_S = 0.63  # issue 15's measurement, when no csound is installed
WIDTHS = (6, 7, 6, 7, 8)  # the stage columns of the table
EMPTY_ORCHESTRA = "sr = 1000\nksmps = 1\nnchnls = 1\n0dbfs = 1\ninstr 1\nendin\n"


def child_times(args: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """(wall s, CPU s) of one child process; a failure stops the benchmark."""
    start = time.perf_counter()
    child = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    if os.waitstatus_to_exitcode(status):
        error = child.stderr.read().decode() if child.stderr else ""
        raise SystemExit(f"{' '.join(args)} failed:\n{error}")
    return wall, usage.ru_utime + usage.ru_stime


def best(args: list[str], runs: int, env: dict[str, str] | None = None) -> tuple[float, float]:
    figures = [child_times(args, env) for _ in range(runs)]
    return min(w for w, _ in figures), min(c for _, c in figures)


def stages(text: str) -> tuple[dict[str, float], float, object]:
    """CPU seconds of parse, resolve, place, realize and assemble, in this process,
    and of the parse by lark alone (``fast=False``: every line through lark)."""
    out = {}
    clock = time.process_time
    with gc_paused():
        start = clock()
        tree = parse_score(text, "bench.drum")
        out["parse"] = clock() - start
        start = clock()
        score, errors = resolve_score_collecting(tree, None, None)
        assert score is not None and not errors, errors
        out["resolve"] = clock() - start
        start = clock()
        program = place(score)
        out["place"] = clock() - start
        start = clock()
        phrases = realize(program)
        out["realize"] = clock() - start
        start = clock()
        assemble(phrases, program)
        out["assemble"] = clock() - start
        start = clock()
        lark = parse_score(text, "bench.drum", fast=False)
        owned = [own(n) if isinstance(n, ast.Note) else n for n in tree.statements]
        assert list(lark.statements) == owned  # the fast path's tree, each note's own
        lark_alone = clock() - start
    return out, lark_alone, program


def csound_score(program) -> str:
    lines = [
        f"i 1 {note.start:.6f} {max(note.spec.length_samples * note.stretch / 1000, 0.001):.6f}"
        for note in program.notes
    ]
    return "\n".join(lines) + "\ne\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="10000,50000,100000")
    parser.add_argument("--runs", type=int, default=3, help="fresh processes per figure (best)")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    env = dict(os.environ)
    env.setdefault("DRUMC_CACHE_DIR", tempfile.mkdtemp(prefix="drumc-bench-cache-"))
    os.environ["DRUMC_CACHE_DIR"] = env["DRUMC_CACHE_DIR"]
    csound = shutil.which("csound")
    drumc = [sys.executable, "-m", "drumc.cli", "check"]
    header = (
        f"{'notes':>7} {'check wall':>10} {'CPU':>6} {'us/note':>8}   "
        f"{'parse':>6} {'resolve':>7} {'place':>6} {'realize':>7} {'assemble':>8}   "
        f"{'us/note: parse':>14} {'resolve':>7} {'place':>6}   {'lark alone':>10}"
    )
    print("stage columns: CPU s in this process (lark alone: the parse without the fast path)")
    parse_score(score_text(5), "warm.drum")  # lark's parser is built once per process
    print(header)
    last = None
    with tempfile.TemporaryDirectory() as folder:
        for n in sizes:
            text = score_text(n)
            path = Path(folder) / f"bench{n}.drum"
            path.write_text(text, encoding="utf-8")
            child_times([*drumc, str(path)], env)  # warms the stroke cache
            wall, cpu = best([*drumc, str(path)], args.runs, env)
            times, lark_alone, program = stages(text)
            per_note = (1e6 * times[k] / n for k in ("parse", "resolve", "place"))
            print(
                f"{n:>7} {wall:>9.2f}s {cpu:>5.2f}s {1e6 * wall / n:>8.1f}   "
                + " ".join(f"{t:>{w}.2f}" for t, w in zip(times.values(), WIDTHS, strict=True))
                + "   {:>14.1f} {:>7.1f} {:>6.1f}".format(*per_note)
                + f"   {lark_alone:>9.2f}s"
            )
            last = (n, wall, cpu, program)
        assert last is not None
        compare(*last, Path(folder), csound, args.runs)


def compare(n: int, wall: float, cpu: float, program, folder: Path, csound, runs: int) -> None:
    """Csound's pass over the same notes, and the ratio against the target."""
    if csound is None:
        print(f"csound not found: the issue's {ISSUE_CSOUND_S} s stands in")
        cs_wall = cs_cpu = ISSUE_CSOUND_S
    else:
        (folder / "empty.orc").write_text(EMPTY_ORCHESTRA, encoding="utf-8")
        (folder / "bench.sco").write_text(csound_score(program), encoding="utf-8")
        run = [csound, "-n", "-d", "-m0", str(folder / "empty.orc"), str(folder / "bench.sco")]
        cs_wall, cs_cpu = best(run, max(runs, 3))
        print(f"csound, the same {n} notes, empty instrument: {cs_wall:.2f} s wall", end=" ")
        print(f"{cs_cpu:.2f} s CPU")
    ratio, cpu_ratio = wall / cs_wall, cpu / cs_cpu
    verdict = "met" if ratio <= TARGET_RATIO else "missed"
    print(
        f"drumc check / csound at {n} notes: {ratio:.1f}x wall, {cpu_ratio:.1f}x CPU "
        f"(target <= {TARGET_RATIO:g}x: {verdict})"
    )


if __name__ == "__main__":
    main()
