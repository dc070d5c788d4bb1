"""Onset audio: a snare drum (synthesized, or a user's sample) at every impact.

The voice of one impact at speed v (rad/s) is

    CALIBRATION · v · [(1 − b(v))·dark + b(v)·bright + w(v)·wires]

with the templates of ``drumc.render.snare``; b(v) and w(v) grow with speed,
so harder impacts are louder, brighter and buzzier.  The gain is fixed (no
per-file normalisation), so levels compare across files: an isolated impact
peaks near ``CALIBRATION · v`` full scale.  Onsets are placed to 1/PHASES of
a sample.  Files are rendered and written in blocks, so memory does not grow
with the length of the piece; samples over full scale are counted and
reported (ClipWarning), never clipped silently.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import functools
import io
import math
import os
import shutil
import sys
import threading
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf

from .. import memo
from ..errors import DrumcError, ParameterError
from ..outputs import atomic_path, signals_held
from . import register, snare
from .snare import PHASES, WIRE_VARIANTS, Voice, load_sample, ring_seconds

__all__ = [
    "render_onsets",
    "render_blocks",
    "write_wav",
    "AudioReport",
    "ClipWarning",
    "load_sample",
    "ring_seconds",
]

CALIBRATION = 0.015  # full scale per rad/s: headroom for the overlapping rings of fast strokes
BRIGHT_SPEED = 8.0  # rad/s at which the bright voice makes up half the mix
WIRE_MAX = 0.35  # wire noise RMS relative to the membrane peak at very high speed
WIRE_SPEED = 4.0  # rad/s at which the wires reach half of WIRE_MAX

SUBTYPES = ("PCM_16", "PCM_24", "FLOAT")
RATE_RANGE = (8000, 384000)
BLOCK_SAMPLES = 1 << 18  # about 6 s at 44.1 kHz per write
MEMO_SAMPLES = 1 << 14  # samples per block a watch session keeps rendered between builds


class ClipWarning(UserWarning):
    """Rendered audio exceeds full scale; PCM files are clipped at +/-1."""


@dataclass(frozen=True)
class AudioReport:
    """What a file render wrote: samples, peak |x| and how many samples clipped."""

    samples: int
    sample_rate: int
    peak: float
    clipped: int

    @property
    def duration(self) -> float:
        return self.samples / self.sample_rate


@dataclass(frozen=True)
class _Plan:
    """Per impact, sorted by start sample: start, phase, and the voice's mix gains."""

    start: np.ndarray  # (k,) int64 first sample touched
    phase: np.ndarray  # (k,) int64 template row
    gains: np.ndarray  # (k, tone rows) float32
    wire_gain: np.ndarray  # (k,) float32
    wire_variant: np.ndarray  # (k,) int64 row of Voice.wires


def _plan(
    times: np.ndarray,
    speeds: np.ndarray,
    voice: Voice,
    rate: int,
    seed: int,
    noise: float = WIRE_MAX,
) -> _Plan:
    ticks = np.round(times * rate * PHASES).astype(np.int64)  # in 1/PHASES samples
    start = -(-ticks // PHASES)
    phase = start * PHASES - ticks
    amp = CALIBRATION * speeds
    if voice.tone.shape[0] == 1:
        gains = amp[:, None]
    else:
        bright = speeds / (speeds + BRIGHT_SPEED)
        gains = np.stack([amp * (1 - bright), amp * bright], axis=1)
    wire_gain = amp * noise * speeds / (speeds + WIRE_SPEED)
    # Their own random stream, so the choice does not depend on how the noise was drawn.
    variants = np.random.default_rng([seed, 1]).integers(0, WIRE_VARIANTS, len(times))
    order = np.argsort(start, kind="stable")
    return _Plan(
        start[order],
        phase[order],
        gains[order].astype(np.float32),
        wire_gain[order].astype(np.float32),
        variants[order],
    )


def _render_block(voice: Voice, plan: _Plan, b0: int, b1: int) -> np.ndarray:
    """Samples [b0, b1) of the mix, (b1 − b0,) float32; the same values however blocks are cut."""
    out = np.zeros(b1 - b0, dtype=np.float32)
    # One scratch buffer for every product: no allocation per impact.  (BLAS saxpy
    # would fuse the two passes but spawns threads that cost more than they save.)
    scratch = np.empty(voice.length, dtype=np.float32)
    first, last = np.searchsorted(plan.start, [b0 - voice.length + 1, b1])
    for i in range(first, last):
        n0, k = int(plan.start[i]), int(plan.phase[i])
        lo, hi = max(n0, b0), min(n0 + voice.length, b1)
        part, tmp = out[lo - b0 : hi - b0], scratch[: hi - lo]
        for row, gain in zip(voice.tone, plan.gains[i], strict=True):
            part += np.multiply(row[k, lo - n0 : hi - n0], gain, out=tmp)
        if voice.wires is not None:
            hi = min(n0 + voice.wires.shape[1], b1)
            if hi > lo:
                burst = voice.wires[plan.wire_variant[i], lo - n0 : hi - n0]
                out[lo - b0 : hi - b0] += np.multiply(burst, plan.wire_gain[i], out=tmp[: hi - lo])
    return out


Block = tuple[np.ndarray, float, int]  # samples ready to write, peak |x|, samples over 1


def _span(voice: Voice, plan: _Plan, b0: int, b1: int, subtype: str) -> Block:
    """Samples [b0, b1) ready to write; in a watch session, made of blocks of
    ``MEMO_SAMPLES`` kept between builds.

    A block's samples depend only on the voice and on the plan rows of the
    impacts that reach into it, so a block whose rows are unchanged is reused,
    already encoded as 16-bit PCM for a PCM_16 file (by libsndfile, as if the
    file were written from floats).
    """
    active = memo.blocks()
    if active is None:
        return _block(voice, plan, b0, b1, subtype)
    parts = []
    columns = [getattr(plan, f.name) for f in dataclasses.fields(plan)]
    for c0 in range(b0, b1, MEMO_SAMPLES):
        c1 = min(c0 + MEMO_SAMPLES, b1)
        first, last = np.searchsorted(plan.start, [c0 - voice.length + 1, c1])
        rows = [column[first:last].tobytes() for column in columns]
        # The template arrays are named by id(); the entry holds the voice, so while
        # the entry lives no other array can take that id.
        key = ("audio", id(voice.tone), id(voice.wires), subtype, c0, c1, memo.digest(*rows))
        entry: tuple[Voice, Block] = active.get(
            key, functools.partial(_kept, voice, plan, c0, c1, subtype)
        )
        parts.append(entry[1])
    # One write for the span, not one per kept block: libsndfile's cost per call
    # (about 0.1 ms) made 365 small writes most of a watch rebuild's audio time.
    samples = np.concatenate([part[0] for part in parts])
    return samples, max(part[1] for part in parts), sum(part[2] for part in parts)


def _block(voice: Voice, plan: _Plan, b0: int, b1: int, subtype: str) -> Block:
    return _clipped(_render_block(voice, plan, b0, b1), subtype)


def _clipped(out: np.ndarray, subtype: str) -> Block:
    """``out`` ready to write (clipped at ±1 unless FLOAT), its peak and samples over 1."""
    level = np.abs(out)
    over = int(np.count_nonzero(level > 1))
    if over and subtype != "FLOAT":
        np.clip(out, -1, 1, out=out)
    return out, float(level.max()) if len(out) else 0.0, over


def _kept(voice: Voice, plan: _Plan, b0: int, b1: int, subtype: str) -> tuple[Voice, Block]:
    out, peak, over = _block(voice, plan, b0, b1, subtype)
    if subtype == "PCM_16":
        raw = io.BytesIO()
        sf.write(raw, out, 8000, subtype="PCM_16", format="RAW", endian="LITTLE")
        out = np.frombuffer(raw.getvalue(), dtype="<i2")
    return voice, (out, peak, over)


def _check(times, speeds, duration, sample_rate, seed) -> tuple[np.ndarray, np.ndarray, int]:
    """Validated (k,) times and speeds and the total number of samples."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"audio seed must be an integer >= 0, got {seed!r}")
    times = np.asarray(times, dtype=float).reshape(-1)
    speeds = np.asarray(speeds, dtype=float).reshape(-1)
    if times.shape != speeds.shape:
        raise ParameterError(f"got {len(times)} onset times but {len(speeds)} impact speeds")
    lo, hi = RATE_RANGE
    if not (isinstance(sample_rate, (int, np.integer)) and lo <= sample_rate <= hi):
        raise ParameterError(
            f"audio sample rate must be an integer in {lo}..{hi} Hz, got {sample_rate!r}"
        )
    if not (math.isfinite(duration) and duration > 0):
        raise ParameterError(f"audio duration must be > 0 s, got {duration!r}")
    if not np.all(np.isfinite(times) & (times >= 0)):
        raise ParameterError("onset times must be finite and >= 0 s")
    if not np.all(np.isfinite(speeds) & (speeds >= 0)):
        raise ParameterError("impact speeds must be finite and >= 0 rad/s")
    return times, speeds, int(math.ceil(duration * sample_rate))


def _prepare(times, speeds, duration, sample_rate, seed, snares, sample):
    times, speeds, total = _check(times, speeds, duration, sample_rate, seed)
    voice = snare.voice(int(sample_rate), bool(snares), sample, seed)
    audible = speeds > 0
    return voice, _plan(times[audible], speeds[audible], voice, int(sample_rate), seed), total


def _warn_clipping(clipped: int, peak: float, fate: str) -> None:
    """``fate``: what happened to the samples over full scale, for the message."""
    if clipped:
        warnings.warn(
            f"onset audio exceeds full scale in {clipped} samples (peak {peak:.2f}); {fate}",
            ClipWarning,
            stacklevel=3,
        )


def render_onsets(
    times, speeds, duration, *, sample_rate=44100, seed=0, snares=True, sample=None
) -> np.ndarray:
    """Calibrated snare audio of impacts, in one piece.

    Parameters
    ----------
    times : (k,) array_like
        Impact times in s (any order, sub-sample precision kept to 1/PHASES).
    speeds : (k,) array_like
        Impact speeds in rad/s, >= 0 (0 is silent).
    duration : float
        Length of the result in s; impacts after it are cut off.
    sample_rate : int
        Hz.
    seed : int
        Seeds the snare-wire noise; the same seed gives the same samples.
    snares : bool
        Snare wires on (noise, shorter ring) or off.
    sample : str | os.PathLike | (m,) array_like | None
        A one-shot to play instead of the synthesizer, scaled only by speed
        (normalised once to peak 1, so the calibration still holds).

    Returns
    -------
    (ceil(duration · sample_rate),) float32
        Not clipped; a ClipWarning is issued if any |x| > 1.
    """
    voice, plan, total = _prepare(times, speeds, duration, sample_rate, seed, snares, sample)
    out = _render_block(voice, plan, 0, total)
    peak = float(np.abs(out).max()) if total else 0.0
    _warn_clipping(int(np.count_nonzero(np.abs(out) > 1)), peak, "the samples are not clipped")
    return out


def render_blocks(
    times,
    speeds,
    duration,
    *,
    sample_rate=44100,
    seed=0,
    snares=True,
    sample=None,
    block_samples=BLOCK_SAMPLES,
):
    """The samples of :func:`render_onsets`, as consecutive float32 blocks of at most
    ``block_samples`` (for playing while rendering: memory does not grow with the piece)."""
    voice, plan, total = _prepare(times, speeds, duration, sample_rate, seed, snares, sample)
    for b0 in range(0, total, block_samples):
        yield _render_block(voice, plan, b0, min(b0 + block_samples, total))


def write_wav(
    target,
    times,
    speeds,
    duration,
    *,
    sample_rate=44100,
    subtype="PCM_16",
    seed=0,
    snares=True,
    sample=None,
    block_samples=BLOCK_SAMPLES,
    progress=None,
) -> AudioReport:
    """Render like :func:`render_onsets` straight into a WAV file, block by block.

    ``target`` is a path (written atomically) or a binary file object.
    ``subtype`` is one of SUBTYPES.  Memory stays O(block_samples) plus the
    templates, whatever the duration.  ``progress(fraction)``, if given, is
    called after every block.
    """
    if subtype not in SUBTYPES:
        raise ParameterError(f"audio format must be one of {', '.join(SUBTYPES)}, got {subtype!r}")
    if not (isinstance(block_samples, int) and block_samples > 0):
        raise ParameterError(f"block_samples must be a positive integer, got {block_samples!r}")
    voice, plan, total = _prepare(times, speeds, duration, sample_rate, seed, snares, sample)
    span = functools.partial(_span, voice, plan, subtype=subtype)
    return _write_target(target, span, total, sample_rate, subtype, block_samples, progress)


def write_rendered(target, render, total, sample_rate, subtype, block_samples, progress):
    """Write ``render(b0, b1)`` → samples [b0, b1) for b0 < ``total``, block by block.

    The next block is rendered on a second thread while this one is encoded and
    written (numpy and libsndfile release the GIL): on two cores the mixing and
    the file writing overlap.  Every block is still rendered alone and written in
    order, so the file is the same as rendering them one after the other; at most
    two blocks are in memory.
    """
    ahead: dict[int, concurrent.futures.Future] = {}

    def span(b0: int, b1: int) -> Block:
        current = ahead.pop(b0, None) or pool.submit(render, b0, b1)
        if b1 < total:
            ahead[b1] = pool.submit(render, b1, min(b1 + block_samples, total))
        return _clipped(current.result(), subtype)

    with concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="drumc-audio") as pool:
        try:
            return _write_target(target, span, total, sample_rate, subtype, block_samples, progress)
        finally:
            for future in ahead.values():  # a failed write: do not render the rest
                future.cancel()


def _write_target(target, render, total, sample_rate, subtype, block_samples, progress):
    """``render(b0, b1)`` → the Block of samples [b0, b1), written to a path or file."""
    if isinstance(target, (str, os.PathLike)):
        with atomic_path(target) as tmp, contextlib.ExitStack() as opened:
            if threading.current_thread() is threading.main_thread():
                # To a path libsndfile opens itself: through a Python file every block
                # calls back into Python, where a signal can land and be lost (seen as
                # a traceback on SIGTERM).
                out: Path | _Guarded = tmp
            else:
                # A worker thread (drumc build --watch) never runs a signal handler:
                # through a Python file, which spares libsndfile's fsync on close
                # (20-110 ms for Alive's 12 MB, most of a watch rebuild's audio).
                out = _Guarded(opened.enter_context(open(tmp, "wb")))
            report = _write_blocks(
                out, render, total, sample_rate, subtype, block_samples, progress
            )
    else:
        target = _Guarded(target)
        report = _write_blocks(target, render, total, sample_rate, subtype, block_samples, progress)
    fate = "kept unclipped in the FLOAT file" if subtype == "FLOAT" else "clipped at +/-1"
    _warn_clipping(report.clipped, report.peak, fate)
    return report


class _Guarded:
    """A file for libsndfile's virtual I/O whose failures are kept, not printed: an
    exception raised in those callbacks (a full disk, or SIGTERM or Ctrl-C arriving
    there) would be printed as a traceback and swallowed.  ``_write_blocks`` raises
    it again once libsndfile has returned."""

    def __init__(self, file):
        self.file, self.error = file, None

    def _kept(self, call, *args, failed: int = 0):
        try:
            return call(*args)
        except BaseException as error:  # noqa: BLE001 - re-raised by _write_blocks
            self.error = self.error or error
            return failed  # a short write or a failed seek: libsndfile gives up

    def write(self, data) -> int:
        return self._kept(self.file.write, data)

    def seek(self, offset: int, whence: int = 0) -> int:
        return self._kept(self.file.seek, offset, whence, failed=-1)

    def tell(self) -> int:
        return self._kept(self.file.tell, failed=-1)

    def __getattr__(self, name):
        return getattr(self.file, name)


def _write_blocks(target, render, total, rate, subtype, block, progress) -> AudioReport:
    try:
        report = _write_blocks_raw(target, render, total, rate, subtype, block, progress)
    except (sf.LibsndfileError, AssertionError) as error:
        kept = getattr(target, "error", None)
        if kept is None and isinstance(error, AssertionError):
            raise
        _raise_kept(kept)
        raise _disk_error(target, kept or error) from None
    kept = getattr(target, "error", None)
    _raise_kept(kept)
    if kept is not None:
        raise _disk_error(target, kept)
    return report


def _raise_kept(error: BaseException | None) -> None:
    """A signal, Ctrl-C or bug kept by ``_Guarded`` goes on as itself (a write failure,
    an OSError, becomes the disk error instead)."""
    if error is not None and not isinstance(error, OSError):
        raise error


def _disk_error(target, error) -> DrumcError:
    """libsndfile says only "System error." for a full disk: name the cause we can see."""
    where = getattr(target, "name", target)
    free = shutil.disk_usage(os.path.dirname(os.path.abspath(where))).free
    return DrumcError(f"cannot write the audio file: {error} ({free:,} bytes free on its disk)")


def _write_blocks_raw(target, render, total, rate, subtype, block, progress) -> AudioReport:
    peak, clipped = 0.0, 0
    # libsndfile calls back into Python to write a Python file: a signal handled
    # inside such a callback would be printed and lost, so each call holds them.
    with signals_held():
        f = sf.SoundFile(target, "w", samplerate=rate, channels=1, subtype=subtype, format="WAV")
    try:
        for b0 in range(0, total, block):
            out, top, over = render(b0, min(b0 + block, total))
            peak, clipped = max(peak, top), clipped + over
            with signals_held():
                f.write(out)  # int16 blocks are copied, float32 ones converted
            if progress is not None:
                progress(min(b0 + block, total) / total)
    finally:
        with signals_held():
            f.close()
    return AudioReport(total, rate, peak, clipped)


def _terminal_progress(fraction: float) -> None:
    print(
        f"\rdrumc: audio {100 * fraction:3.0f} %",
        end="\n" if fraction >= 1 else "",
        file=sys.stderr,
    )


def stream_onsets(stream, options: dict) -> tuple[np.ndarray, np.ndarray, float]:
    """(k,) impact times and speeds of ``stream`` and the audio's duration, s: the
    stream's, or longer so the last impact rings out instead of being cut."""
    rate = options.get("audio_rate", 44100)
    # From the columns: one Onset object per impact would cost more than the lookups.
    times = np.array(stream.onsets.times, dtype=float)
    speeds = np.array(stream.onsets.speeds, dtype=float)
    ring = ring_seconds(bool(options.get("snares", True)))
    duration = max(stream.duration, float(times.max()) + ring if len(times) else 0.0, 1 / rate)
    return times, speeds, duration


@register(
    "audio",
    ".wav",
    "synthesized snare audio of the impacts (WAV)",
    options=("audio_rate", "audio_format", "seed", "snares", "sample", "progress"),
)
def write(stream, path, options: dict) -> None:
    """Options: audio_rate (44100), audio_format ("PCM_16"), seed (0), snares (True), sample."""
    if options.get("kit") is not None:  # a kit: every drum in its own voice
        from .kit_audio import write_kit

        return write_kit(stream, path, options, options["kit"])
    rate = options.get("audio_rate", 44100)
    times, speeds, duration = stream_onsets(stream, options)
    write_wav(
        path,
        times,
        speeds,
        duration,
        sample_rate=rate,
        subtype=options.get("audio_format", "PCM_16"),
        seed=options.get("seed", 0),
        snares=options.get("snares", True),
        sample=options.get("sample"),
        # Only long renders on a terminal are worth a progress line.
        progress=_terminal_progress if options.get("progress") and duration > 60 else None,
    )
