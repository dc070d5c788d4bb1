"""Kit benchmark: a 10-minute, 6,000-hit groove on three arms, compiled and rendered.

    .venv/bin/python bench/kit.py [--bars 300]

The score (generated: hi-hat eighths by R, sixteenth offbeats on
snare and tom by L, quarter-note kicks by K: 20 hits per 2 s bar at 120 bpm)
is compiled per arm (parse → stick → realize →
assemble → verify, warm stroke cache) and its kit audio (every drum in its
own voice, 44.1 kHz) written to a temporary WAV.  Target on the project
machine: compile + audio ≤ 1.5 s.  Figures are printed, never asserted.

Csound comparison (issue 12: the kit's audio 5x faster than Csound's modal
snare on the same hits).  The bench writes a Csound orchestra and score and
runs the installed ``csound -d -m0 -W -o FILE`` (apt: ``csound``) on them:

- the score: one ``i1`` note per hit of drumc's kit render, at its impact
  time (s, at 60 bpm so beats are seconds), p4 its impact speed (rad/s);
- the instrument, a modal snare at 44.1 kHz (ksmps 32, sample-accurate
  note starts): the struck membrane as a bank of ten resonant ``mode``
  filters at the circular membrane's mode ratios (1, 1.594, 2.136, 2.296,
  2.653, 2.918, 3.156, 3.501, 3.600, 3.652, on a 185 Hz fundamental, the
  values of drumc.render.snare), each with Q = π·f·τ for the 1/e decay
  τ = 0.09 s / ratio^0.7, excited per hit by one impulse (``mpulse``) whose
  amplitude follows the impact speed, the upper modes weighted up with the
  speed (brighter when harder); plus the wires: white noise band-passed
  2-9 kHz (``butterhp`` then ``butterlp``) under a 1 ms attack, 60 ms
  exponential decay, scaled by the speed too.  Each note lasts 0.62 s (the
  fundamental 60 dB down), as drumc's snare template does.

The comparison prints drumc's compile + kit audio, Csound's wall time
(process start to WAV written) and the ratio against the 5x target.  Without
``csound`` on the PATH it says so and prints drumc's figures only.
"""

from __future__ import annotations

import argparse
import math
import resource
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from drumc.compiler import compile_score
from drumc.ensemble import KitCompilation
from drumc.render import load_all

TARGET_S = 1.5
CSOUND_TARGET = 5.0  # Csound's time over drumc's, at least
MODE_RATIOS = (1.0, 1.594, 2.136, 2.296, 2.653, 2.918, 3.156, 3.501, 3.600, 3.652)
FUNDAMENTAL_HZ = 185.0
DECAY_S = 0.09  # 1/e time of the fundamental; tau_m = DECAY_S / ratio**0.7
NOTE_S = 0.62  # the fundamental 60 dB down: DECAY_S * 3 * ln 10
SPEED_FULL = 10.0  # rad/s: an impact this fast is full scale
WIRE_DECAY_S = 0.06  # 1/e time of the wires, as drumc.render.snare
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
        t0, c0 = time.perf_counter(), time.process_time()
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
        total_cpu = time.process_time() - c0
    hits, minutes = len(compilation.stream.onsets), compilation.stream.duration / 60
    print(f"kit groove: {minutes:.1f} min, {hits} hits on {len(compilation.arms)} arms")
    print(f"compile (warm cache): {t1 - t0:.2f} s")
    print(f"kit audio (44.1 kHz): {t2 - t1:.2f} s ({cpu:.2f} s of CPU on its two threads)")
    print(f"compile + audio: {t2 - t0:.2f} s (target <= {TARGET_S} s)")
    onsets = compilation.stream.onsets
    compare_csound(onsets.times, onsets.speeds, t2 - t0, total_cpu)


def csound_orchestra() -> str:
    """The modal snare (see the module doc): ten ``mode`` resonators and band-passed wires."""
    modes = []
    for m, ratio in enumerate(MODE_RATIOS):
        freq = FUNDAMENTAL_HZ * ratio
        q = math.pi * freq * DECAY_S / ratio**0.7
        weight = f"{1 / (1 + m):.4f}" + ("" if m == 0 else " * ibright")
        modes.append(f"  amem += mode(aimp * {weight}, {freq:.3f}, {q:.3f})")
    body = "\n".join(modes)
    return f"""sr = 44100
ksmps = 32
nchnls = 1
0dbfs = 1

instr 1
  ispeed = p4 / {SPEED_FULL}
  ibright = min(ispeed, 1)
  aimp mpulse ispeed, 0
  amem = 0
{body}
  anoise noise 1, 0
  awires butterlp butterhp(anoise, 2000), 9000
  aenv linseg 0, 0.001, 1, p3 - 0.001, 1
  adecay expseg 1, p3, exp(-p3 / {WIRE_DECAY_S})
  out 0.05 * amem + 0.3 * ispeed * awires * aenv * adecay
endin
"""


def csound_score(times, speeds) -> str:
    """One ``i1`` per hit: its time (60 bpm: beats are seconds) and speed."""
    lines = [f"i1 {t:.6f} {NOTE_S} {v:.6f}" for t, v in zip(times, speeds, strict=True) if v > 0]
    return "t 0 60\n" + "\n".join(lines) + "\ne\n"


def compare_csound(times, speeds, drumc_s: float, drumc_cpu: float) -> None:
    """Csound's modal snare on the same hits, and the ratio against the target."""
    csound = shutil.which("csound")
    if csound is None:
        print("csound not found (apt-get install csound): no comparison")
        return
    with tempfile.TemporaryDirectory() as folder:
        orc, sco, wav = (Path(folder) / f"snare.{x}" for x in ("orc", "sco", "wav"))
        orc.write_text(csound_orchestra())
        sco.write_text(csound_score(times, speeds))
        run = [csound, "-d", "-m0", "--sample-accurate", "-W", "-o", str(wav), str(orc), str(sco)]
        t0, c0 = time.perf_counter(), _children_cpu()
        done = subprocess.run(run, capture_output=True, text=True)
        cs, cs_cpu = time.perf_counter() - t0, _children_cpu() - c0
        if done.returncode != 0 or not wav.is_file():
            raise SystemExit(f"csound failed ({done.returncode}):\n{done.stderr[-2000:]}")
        seconds = wav.stat().st_size / 2 / 44100
    print(
        f"csound modal snare, the same {len(times)} hits ({seconds / 60:.1f} min WAV): "
        f"{cs:.2f} s wall, {cs_cpu:.2f} s CPU"
    )
    ratio, cpu_ratio = cs / drumc_s, cs_cpu / drumc_cpu
    verdict = "met" if ratio >= CSOUND_TARGET else "missed"
    print(
        f"csound / drumc (compile + kit audio, {drumc_s:.2f} s wall, {drumc_cpu:.2f} s CPU): "
        f"{ratio:.1f}x wall, {cpu_ratio:.1f}x CPU (target >= {CSOUND_TARGET:g}x: {verdict})"
    )


def _children_cpu() -> float:
    """CPU seconds (user + system) of the finished child processes so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


if __name__ == "__main__":
    main()
