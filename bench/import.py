"""Import benchmark: a 5-minute, 4-voice MIDI groove (about 3,000 hits) imported and built.

    .venv/bin/python bench/import.py [--bars 150]

The groove (generated, seeded: closed hi-hat eighths, snare backbeats with a
ghost note, kick on every eighth but 2 and 4, the floor tom on the "e" of 1
and 3: 19 hits a bar; each a few ticks off the grid, velocities humanized; 128 bpm,
125 bpm from half way) is written as a type-1 MIDI file, then
``drumc import`` and ``drumc build`` run in fresh processes, as a user runs
them ("cold": a new interpreter, an empty stroke cache in a temporary folder).
The import compiles the score it writes (to prove every hit playable) and
stores that compile (``drumc.compiled``), which the build reuses; the build
is also timed with that entry removed, compiling again.
Target on the project machine: import + build <= 5 s.  Each figure is the wall
time and, in brackets, the CPU time of the process (user + system: what a
loaded machine does not inflate).  The build writes every output; it is also
timed without the ROS bag (one rosbags message per tick and arm) and as
``drumc check`` (the compile alone); with ``--outputs``, each output alone
(``drumc build --only X``, a fresh process each: the compile included).
Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import os
import random
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mido

TARGET_S = 5.0
PPQ = 480


def groove(bars: int, seed: int = 7) -> list[tuple[int, int, int]]:
    rng = random.Random(seed)
    sixteenth = PPQ // 4
    hits = []
    for bar in range(bars):
        base = bar * 4 * PPQ
        for e in range(8):
            hits.append((base + e * PPQ // 2, 42, rng.randint(55, 95)))
        for beat in (1, 3):
            hits.append((base + beat * PPQ, 38, rng.randint(100, 120)))
        hits.append((base + 15 * sixteenth, 38, rng.randint(25, 40)))  # a ghost note
        for tick in (
            0,
            2 * sixteenth,
            6 * sixteenth,
            8 * sixteenth,
            10 * sixteenth,
            14 * sixteenth,
        ):
            hits.append((base + tick, 36, rng.randint(90, 115)))
        for k in (1, 9):  # the floor tom on the "e" of beats 1 and 3
            hits.append((base + k * sixteenth, 43, rng.randint(60, 90)))
    return [(max(0, t + rng.randint(-6, 6)), n, v) for t, n, v in hits]


def write_midi(path: Path, bars: int) -> int:
    midi = mido.MidiFile(type=1, ticks_per_beat=PPQ)
    half = bars // 2 * 4 * PPQ
    conductor = [
        (0, mido.MetaMessage("set_tempo", tempo=468_750)),
        (0, mido.MetaMessage("time_signature", numerator=4, denominator=4)),
        (half, mido.MetaMessage("set_tempo", tempo=480_000)),
    ]
    hits = groove(bars)
    notes = []
    for tick, note, vel in hits:
        notes.append((tick, mido.Message("note_on", channel=9, note=note, velocity=vel)))
        notes.append((tick + 10, mido.Message("note_off", channel=9, note=note)))
    for events in (conductor, notes):
        track, now = mido.MidiTrack(), 0
        for tick, msg in sorted(events, key=lambda e: (e[0], e[1].type != "note_off")):
            track.append(msg.copy(time=tick - now))
            now = tick
        midi.tracks.append(track)
    midi.save(path)
    return len(hits)


def timed(*args: str, env: dict) -> tuple[float, float]:
    """(wall s, CPU s) of ``drumc ARGS`` in a fresh process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "drumc.cli", *args], check=True, env=env, stdout=subprocess.DEVNULL
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime


def shown(figure: tuple[float, float]) -> str:
    return f"{figure[0]:.2f} s ({figure[1]:.2f} s CPU)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bars", type=int, default=160)
    parser.add_argument(
        "--outputs", action="store_true", help="also time each output alone (--only X)"
    )
    args = parser.parse_args()
    alone: dict[str, tuple[float, float]] = {}
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        n = write_midi(root / "groove.mid", args.bars)
        env = {**os.environ, "DRUMC_CACHE_DIR": str(root / "cache")}
        t_import = timed(
            "import", str(root / "groove.mid"), "-o", str(root / "groove.drum"), env=env
        )
        score = str(root / "groove.drum")
        t_build = timed("build", score, "-o", str(root / "out"), env=env)
        shutil.rmtree(root / "cache" / "compile")  # the same build, compiling the score again
        t_again = timed("build", score, "-o", str(root / "out3"), env=env)
        t_nobag = timed("build", score, "-o", str(root / "out2"), "--no-rosbag", env=env)
        t_check = timed("check", score, env=env)
        t_warm = timed("import", str(root / "groove.mid"), "-o", score, env=env)
        if args.outputs:
            from drumc.render import load_all

            for name in load_all():
                out = str(root / f"only-{name}")
                alone[name] = timed("build", score, "-o", out, "--only", name, env=env)
        solved = len(list((root / "cache" / "solve").glob("*.json")))
    total = (t_import[0] + t_build[0], t_import[1] + t_build[1])
    print(f"groove: {args.bars} bars, {n} hits, 4 voices; {solved} solved strokes")
    print(f"drumc import (cold process, empty cache): {shown(t_import)}")
    print(f"drumc build of the imported score, all outputs: {shown(t_build)}")
    print(f"  (its compile reused from the import; compiling it again: {shown(t_again)})")
    print(f"import + build: {shown(total)} (target <= {TARGET_S} s)")
    print(f"drumc build without the rosbag: {shown(t_nobag)}")
    print(f"drumc check (the compile alone): {shown(t_check)}")
    print(f"drumc import again (warm cache): {shown(t_warm)}")
    for name, figure in sorted(alone.items(), key=lambda item: -item[1][1]):
        print(f"  drumc build --only {name}: {shown(figure)}")


if __name__ == "__main__":
    main()
