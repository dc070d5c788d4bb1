"""Write stand-in "recordings" for scores/listen/example.toml into DIR/recordings.

Each is a few decaying noise bursts at bounce-like intervals (44.1 kHz mono),
only so the example plan can be exported without real recordings.

Usage: python scores/listen/make_example_recordings.py DIR
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import soundfile as sf

RATE = 44100
NAMES = ("human_gravity_mf", "human_gravity_f", "human_l2h_mf", "human_l2h_p", "robot_l2h_p")


def bounce_train(seed: int, seconds: float = 2.5) -> np.ndarray:
    """(n,) float: bursts whose gaps and levels shrink like a bouncing stick's."""
    rng = np.random.default_rng(seed)
    out = np.zeros(int(seconds * RATE))
    t, gap, level = 0.05, rng.uniform(0.18, 0.26), 0.3
    while gap > 0.01 and t < seconds - 0.1:
        i = int(t * RATE)
        m = min(len(out) - i, 4000)
        out[i : i + m] += level * rng.standard_normal(m) * np.exp(-np.arange(m) / 700)
        t, gap, level = t + gap, gap * 0.8, level * 0.75
    return out


def main(folder: str) -> None:
    target = Path(folder) / "recordings"
    target.mkdir(parents=True, exist_ok=True)
    for seed, name in enumerate(NAMES):
        sf.write(target / f"{name}.wav", bounce_train(seed), RATE)


if __name__ == "__main__":
    main(sys.argv[1])
