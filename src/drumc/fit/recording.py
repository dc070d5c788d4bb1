"""Reading a recording for the fit: mono float samples, refused when unusable.

A clipped recording is refused rather than fitted: the flat tops hide where
each impact's sound rises, and clipping usually means the loudest (first)
impacts, which carry most of the information, are the damaged ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf

from . import RecordingError

CLIP_LEVEL = 0.9  # full scale: a flat run at or above this is clipping
CLIP_RUN = 4  # consecutive identical samples that make a flat run


@dataclass(frozen=True)
class Recording:
    """samples: (n,) float64 mono (channels averaged); rate in Hz; path for messages."""

    samples: np.ndarray
    rate: int
    path: str

    @property
    def duration(self) -> float:
        return len(self.samples) / self.rate


def read_recording(path: str | Path) -> Recording:
    """The samples of a sound file, checked: readable, not empty, not clipped."""
    name = str(path)
    if not Path(name).is_file():
        raise RecordingError(f"recording {name!r} does not exist (or is not a file)")
    try:
        data, rate = sf.read(name, dtype="float64", always_2d=True)
    except (RuntimeError, OSError, ValueError, TypeError) as error:
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise RecordingError(
            f"cannot read recording {name!r}: {reason}",
            hint="give a WAV, FLAC or AIFF file (anything libsndfile reads), or fit an "
            "onset list with --onsets FILE.csv",
        ) from None
    if data.shape[0] == 0:
        raise RecordingError(f"recording {name!r} holds no samples")
    samples = data.mean(axis=1)
    _refuse_clipping(data, rate, name)
    return Recording(samples, int(rate), name)


def _refuse_clipping(data: np.ndarray, rate: int, name: str) -> None:
    """Raise if any channel has CLIP_RUN identical samples at |x| >= CLIP_LEVEL."""
    for channel in data.T:
        runs = flat_runs(channel)
        if runs.size:
            raise RecordingError(
                f"recording {name!r} is clipped: {runs.size} flat run"
                f"{'s' if runs.size != 1 else ''} at full scale, the first at "
                f"{runs[0] / rate:.4f} s",
                hint="record again with less gain: clipping flattens the impacts the fit times",
            )


def flat_runs(x: np.ndarray) -> np.ndarray:
    """Start indices of runs of CLIP_RUN or more identical samples with |x| >= CLIP_LEVEL."""
    loud = np.abs(x) >= CLIP_LEVEL
    same = np.concatenate([[False], (x[1:] == x[:-1]) & loud[1:] & loud[:-1]])
    # same[i]: sample i repeats sample i-1; a run of CLIP_RUN samples has CLIP_RUN-1 repeats.
    edges = np.diff(np.concatenate([[0], same.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    long = stops - starts >= CLIP_RUN - 1
    return starts[long] - 1
