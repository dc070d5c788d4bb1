"""drumc's side of a pair as audio: impacts from a library stroke, an onsets CSV or
a score note, synthesized by ``drumc.render.audio.render_onsets``."""

from __future__ import annotations

import warnings

import numpy as np

from .. import frontend, library
from ..compiler import compile_file
from ..errors import DrumcError
from ..render.audio import render_onsets
from .plan import Source
from .tables import read_table

# A rendered stroke with no partner recording lasts past its last impact by this.
TAIL_SECONDS = 1.0


def render_source(source: Source, sample_rate: int, duration: float | None) -> np.ndarray:
    """Mono float32 audio of ``source`` (a drumc rendering, not a WAV).

    Parameters
    ----------
    source : Source
        kind "stroke", "onsets" or "score".
    sample_rate : int
        Hz.
    duration : float or None
        Length in s unless the source sets its own; None: last impact + 1 s.

    Returns
    -------
    (ceil(duration · sample_rate),) float32
    """
    times, speeds = impacts(source)
    times = times + source.delay
    length = source.duration or duration
    if length is None:
        length = (float(times.max()) if len(times) else 0.0) + TAIL_SECONDS
    with warnings.catch_warnings():
        # Loudness matching rescales the stimulus afterwards; the peak is checked then.
        warnings.simplefilter("ignore")
        return render_onsets(
            times,
            speeds,
            length,
            sample_rate=sample_rate,
            seed=source.seed,
            snares=source.snares,
            sample=None if source.sample is None else str(source.sample),
        )


def impacts(source: Source) -> tuple[np.ndarray, np.ndarray]:
    """(k,) impact times in s from the stimulus start and (k,) speeds in rad/s."""
    if source.kind == "stroke":
        assert source.name is not None  # a plan's stroke source always names its stroke
        return _stroke_impacts(source.name)
    if source.kind == "onsets":
        return _csv_impacts(source.path)
    if source.kind == "score":
        assert source.note is not None  # a plan's score source always gives note=
        return _score_impacts(source.path, source.note)
    raise DrumcError(f"a {source.kind!r} source is not rendered by drumc")


def _stroke_impacts(name: str):
    result = library.simulate(frontend.stroke(name))
    return np.asarray(result.impact_times, float), np.asarray(result.impact_speeds, float)


def _csv_impacts(path):
    times, speeds = [], []
    for row in read_table(path, ("time_s", "speed_rad_s")):
        try:
            t, s = float(row.values["time_s"]), float(row.values["speed_rad_s"])
        except ValueError:
            raise row.error("time_s and speed_rad_s must be numbers") from None
        if not (np.isfinite(t) and np.isfinite(s)) or t < 0 or s < 0:
            raise row.error("time_s and speed_rad_s must be finite and >= 0")
        times.append(t)
        speeds.append(s)
    return np.array(times, float), np.array(speeds, float)


def _score_impacts(path, note: int):
    stream = compile_file(path)
    hits = [o for o in stream.onsets if o.note == note]
    starts = [m.time for m in stream.markers if m.kind == "note" and m.note == note]
    if not starts and not hits:
        raise DrumcError(f"{path} has no note {note}")
    start = starts[0] if starts else hits[0].time
    times = np.array([o.time - start for o in hits], float)
    return times, np.array([o.speed for o in hits], float)
