"""Onsets of one multiple-bounce stroke: detected in audio, or read from a CSV list.

Detection is a spectral flux (docs/fit.md): the STFT's log power, its
half-wave rectified frame-to-frame rise summed over frequency, peaks above an
adaptive threshold (running median plus a multiple of the flux's median
absolute deviation).  Each peak is then refined in the time domain to a
fraction of a millisecond: the signal is high-passed (the stick's broadband
click, not the head's low modes, marks the impact: overlapping rings of the
same modes interfere and blur the envelope), its short-time RMS envelope is
taken, and the onset is where the envelope crosses CROSSING of the way from
the baseline before the impact to the local peak, interpolated between
samples.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import signal
from scipy.ndimage import maximum_filter1d, median_filter, uniform_filter1d

from . import RecordingError
from .recording import Recording

FRAME_S = 0.006  # STFT window (rounded to a power of two in samples): 256 at 44.1 kHz
HOP_S = 0.001  # STFT hop: the coarse onset grid
MEDIAN_S = 0.06  # span of the running median under the threshold
THRESHOLD_MADS = 8.0  # threshold above the running median, in flux MADs
PEAK_S = 0.003  # a flux peak is the largest within ±PEAK_S
HIGHPASS_HZ = 2000.0  # refinement band: above the head's modes
ENVELOPE_S = 0.0005  # RMS window of the refinement envelope (centred: no delay)
CROSSING = 0.2  # the onset: this fraction of the way from baseline to local peak
SEARCH_S = (0.002, 0.003)  # the local peak is sought this long before / after the flux peak
BASELINE_S = (0.004, 0.0015)  # the baseline: median envelope this long before the peak
NOISE_FLOOR_DB = 12.0  # an onset's peak must clear the recording's quiet level by this
QUIET_PERCENTILE = 10  # the quiet level: this percentile of the envelope

MIN_ONSETS = 4  # fewer cannot fix restitution, grip, start and latency
STRAY_MAX = 2  # a group of this many onsets or fewer, apart from the stroke, is stray
GROWTH = 2.5  # a bounce interval never exceeds this many times an earlier one
MAX_GAP_S = 1.0  # nor this long: a rebound that flies a second would nearly stand upright


@dataclass(frozen=True)
class Onsets:
    """times: (k,) s, increasing; levels: (k,) linear peak above baseline (nan if unknown).

    dropped: times of stray onsets set apart from the stroke (see ``one_stroke``).
    """

    times: np.ndarray
    levels: np.ndarray
    dropped: tuple[float, ...] = ()


def spectral_flux(x: np.ndarray, rate: int) -> tuple[np.ndarray, np.ndarray]:
    """(flux (m,), frame centre times (m,) s) of the half-wave rectified log-power rise."""
    n_fft = 1 << max(4, round(math.log2(FRAME_S * rate)))
    hop = max(1, round(HOP_S * rate))
    padded = np.concatenate([np.zeros(n_fft), x, np.zeros(n_fft)])
    frames = np.lib.stride_tricks.sliding_window_view(padded, n_fft)[::hop]
    power = np.abs(np.fft.rfft(frames * np.hanning(n_fft), axis=1)) ** 2
    # Power relative to each bin's median: steady noise contributes ~nothing.
    floor = np.median(power, axis=0) + 1e-30
    level = np.log10(power + floor)
    rise = np.maximum(np.diff(level, axis=0, prepend=level[:1]), 0.0).sum(axis=1)
    centres = (np.arange(len(frames)) * hop + n_fft // 2 - n_fft) / rate
    return rise, centres


def flux_peaks(flux: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Times (s) of flux peaks above the adaptive threshold."""
    step = centres[1] - centres[0] if len(centres) > 1 else HOP_S
    median = median_filter(flux, size=max(3, int(MEDIAN_S / step) | 1), mode="nearest")
    spread = np.median(np.abs(flux - np.median(flux)))
    threshold = median + THRESHOLD_MADS * spread + np.median(flux)
    width = max(1, round(PEAK_S / step))
    top = flux == maximum_filter1d(flux, 2 * width + 1, mode="nearest")
    return centres[np.flatnonzero(top & (flux > threshold) & (flux > 0))]


def envelope(x: np.ndarray, rate: int) -> np.ndarray:
    """(n,) RMS envelope of the high-passed signal, centred window ENVELOPE_S."""
    cutoff = min(HIGHPASS_HZ, 0.25 * rate)
    sos = signal.butter(4, cutoff, "highpass", fs=rate, output="sos")
    high = signal.sosfiltfilt(sos, x) if len(x) > 30 else x
    width = max(1, round(ENVELOPE_S * rate))
    return np.sqrt(np.maximum(uniform_filter1d(high * high, width), 0.0))


def refine(env: np.ndarray, rate: int, coarse: float) -> tuple[float, float] | None:
    """(onset time s, level) near a flux peak at ``coarse`` s; None if no rise is found."""
    lo = max(0, int((coarse - SEARCH_S[0]) * rate))
    hi = min(len(env), int((coarse + SEARCH_S[1]) * rate))
    if hi - lo < 2:
        return None
    peak = lo + int(np.argmax(env[lo:hi]))
    b0 = max(0, peak - int(BASELINE_S[0] * rate))
    b1 = max(b0 + 1, peak - int(BASELINE_S[1] * rate))
    base = float(np.median(env[b0:b1]))
    height = float(env[peak]) - base
    if height <= 0:
        return None
    level = base + CROSSING * height
    j = peak
    while j > b0 and env[j - 1] >= level:
        j -= 1
    if j == 0 or env[j] == env[j - 1]:
        return j / rate, height
    fraction = (level - env[j - 1]) / (env[j] - env[j - 1])
    return (j - 1 + float(fraction)) / rate, height


def detect_onsets(recording: Recording) -> Onsets:
    """Every onset in the recording (not yet checked for being one stroke)."""
    x, rate = recording.samples, recording.rate
    if not np.any(x):
        return Onsets(np.empty(0), np.empty(0))
    flux, centres = spectral_flux(x, rate)
    env = envelope(x, rate)
    quiet = float(np.percentile(env, QUIET_PERCENTILE))
    gate = quiet * 10 ** (NOISE_FLOOR_DB / 20)
    found: dict[int, tuple[float, float]] = {}
    for coarse in flux_peaks(flux, centres):
        refined = refine(env, rate, float(coarse))
        if refined is None or refined[1] <= gate:
            continue
        # Two flux peaks refined onto the same rise are one onset.
        found.setdefault(round(refined[0] * rate), refined)
    pairs = sorted(found.values())
    times = np.array([p[0] for p in pairs])
    levels = np.array([p[1] for p in pairs])
    return _merge_close(times, levels)


def _merge_close(times: np.ndarray, levels: np.ndarray) -> Onsets:
    """Onsets closer than PEAK_S are one (the louder one's time)."""
    keep: list[int] = []
    for i in range(len(times)):
        if keep and times[i] - times[keep[-1]] < PEAK_S:
            if levels[i] > levels[keep[-1]]:
                keep[-1] = i
            continue
        keep.append(i)
    return Onsets(times[keep], levels[keep])


def groups(times: np.ndarray) -> list[np.ndarray]:
    """Indices of runs of onsets that can belong to one stroke.

    A new group starts at a gap longer than MAX_GAP_S or than GROWTH times the
    longest interval of the group so far: bounces only shrink (by c each), and
    a grip let go lengthens them by at most sqrt(accel before / accel after),
    1.75 for a 150 m/s² squeeze released on the Mini-ball.
    """
    out, start, longest = [], 0, 0.0
    for i in range(1, len(times)):
        gap = times[i] - times[i - 1]
        if gap > MAX_GAP_S or (longest > 0 and gap > GROWTH * longest):
            out.append(np.arange(start, i))
            start, longest = i, 0.0
        else:
            longest = max(longest, gap)
    out.append(np.arange(start, len(times)))
    return out


def one_stroke(onsets: Onsets, source: str) -> Onsets:
    """The onsets of the one stroke in ``source``; stray onsets apart from it are dropped.

    Raises RecordingError when there is no stroke (fewer than MIN_ONSETS onsets)
    or several (more than one group larger than STRAY_MAX).
    """
    times = onsets.times
    if len(times) < MIN_ONSETS:
        raise RecordingError(
            f"no stroke detected in {source}: {len(times)} onset"
            f"{'s' if len(times) != 1 else ''} found, a multiple-bounce stroke needs at "
            f"least {MIN_ONSETS}",
            hint="check that the file holds one recorded stroke and is loud enough above its noise",
        )
    big = [g for g in groups(times) if len(g) > STRAY_MAX]
    if len(big) > 1:
        starts = ", ".join(f"{times[g[0]]:.3f} s" for g in big)
        raise RecordingError(
            f"{source} holds several strokes ({len(big)} groups of bounces, starting at "
            f"{starts}): bounce intervals only shrink within one stroke",
            hint="cut the recording to one stroke, or fit each onset group with --onsets",
        )
    if not big or len(big[0]) < MIN_ONSETS:
        raise RecordingError(
            f"no stroke detected in {source}: the {len(times)} onsets found do not form a "
            f"train of {MIN_ONSETS} or more shrinking bounces"
        )
    keep = big[0]
    dropped = tuple(float(t) for t in np.delete(times, keep))
    return Onsets(times[keep], onsets.levels[keep], onsets.dropped + dropped)


TIME_COLUMNS = ("time_s", "time", "onset_s", "onset", "t")
LEVEL_COLUMNS = ("level", "amplitude", "speed_rad_s", "velocity")


def read_onsets_csv(path: str | Path) -> Onsets:
    """Onset times (and levels) from a CSV file.

    A header naming a time column (one of TIME_COLUMNS) and optionally a level
    column (LEVEL_COLUMNS), as drumc's own ``impacts.csv`` and ``onsets.csv``
    have; without a header, the first column is the time in seconds.
    """
    name = str(path)
    try:
        with open(name, newline="", encoding="utf-8") as handle:
            rows = [r for r in csv.reader(handle) if r and any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError) as error:
        raise RecordingError(f"cannot read onset list {name!r}: {error}") from None
    if not rows:
        raise RecordingError(f"onset list {name!r} is empty")
    t_col: int | None
    t_col, l_col, body, first_line = 0, None, rows, 1
    header = [c.strip().lower() for c in rows[0]]
    if not _is_number(header[0]):
        t_col = next((header.index(c) for c in TIME_COLUMNS if c in header), None)
        if t_col is None:
            raise RecordingError(
                f"onset list {name!r}: no time column in the header "
                f"({', '.join(rows[0])}); name it one of {', '.join(TIME_COLUMNS)}"
            )
        l_col = next((header.index(c) for c in LEVEL_COLUMNS if c in header), None)
        body, first_line = rows[1:], 2
    times, levels = [], []
    for line, row in enumerate(body, start=first_line):
        times.append(_cell(row, t_col, name, line))
        levels.append(_cell(row, l_col, name, line) if l_col is not None else math.nan)
    order = np.argsort(times, kind="stable")
    return Onsets(np.array(times)[order], np.array(levels)[order])


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _cell(row: list[str], column: int, name: str, line: int) -> float:
    try:
        value = float(row[column])
    except (IndexError, ValueError):
        cell = row[column] if column < len(row) else "(missing)"
        raise RecordingError(f"{name}:{line}: not a number: {cell!r}") from None
    if not math.isfinite(value):
        raise RecordingError(f"{name}:{line}: not a finite number: {value!r}")
    return value
