"""Onset audio: a synthesized snare drum (or a user's sample) at every impact.

The voice of one impact at speed v (rad/s) is

    CALIBRATION · v · [(1 − b(v))·dark + b(v)·bright + w(v)·envelope·wires]

``dark`` and ``bright`` are sums of exponentially decaying membrane modes
(ideal circular membrane frequency ratios) plus a short stick click, with the
high modes weighted up in ``bright``; ``wires`` is one of WIRE_VARIANTS
segments of band-passed seeded noise (the snare wires) under a fast-attack
envelope, picked at random per impact.  b(v) and w(v) grow with speed, so
harder impacts are louder, brighter and buzzier.  The gain is fixed (no
per-file normalisation), so levels compare across files: an isolated impact
peaks near ``CALIBRATION · v`` full scale.

Onsets are placed to 1/PHASES of a sample: the modal templates are
precomputed at PHASES sub-sample offsets of their analytic formula, so no
interpolation filter smears the attack (the wire noise, having no phase to
keep, starts on the sample grid).  Files are rendered in blocks, so memory does not grow with
the length of the piece.
"""

from __future__ import annotations

import functools
import math
import os
import sys
import warnings
from dataclasses import dataclass

import numpy as np
import soundfile as sf

from ..errors import ParameterError
from ..outputs import atomic_path
from . import register

# Ratios of the first circular-membrane modes (zeros of Bessel J_n) to the (0,1) mode.
MODE_RATIOS = (1.0, 1.594, 2.136, 2.296, 2.653, 2.918, 3.156, 3.501, 3.600, 3.652)
FUNDAMENTAL_HZ = 185.0  # a 14-inch snare batter head, medium tension
# Relative mode amplitudes for a strike between centre and rim (dark / bright voice).
DARK_GAINS = (1.0, 0.55, 0.35, 0.30, 0.18, 0.14, 0.09, 0.07, 0.06, 0.05)
BRIGHT_GAINS = (1.0, 0.80, 0.70, 0.65, 0.55, 0.50, 0.42, 0.38, 0.35, 0.33)
DECAY_S = 0.09  # 1/e time of the fundamental with the snares on
DECAY_EXPONENT = 0.7  # tau_m = DECAY_S / ratio**0.7: losses grow with frequency
SNARES_OFF_DECAY = 2.0  # the wires damp the heads; without them the drum rings longer
# Stick click: (Hz, 1/e time s, gain in the dark voice, gain in the bright voice).
CLICK_MODES = ((3400.0, 0.0009, 0.10, 0.45), (5700.0, 0.0005, 0.05, 0.35))
WIRE_BAND_HZ = (2000.0, 9000.0)
WIRE_ATTACK_S = 0.001
WIRE_DECAY_S = 0.06
TAIL_DB = 60.0  # templates end where the slowest component has fallen by this much
TAPER_FRACTION = 0.1  # raised-cosine fade over the template's last 10 %
PHASES = 32  # sub-sample onset resolution: 1/32 sample
WIRE_VARIANTS = 16  # distinct seeded wire-noise bursts, one picked at random per impact

CALIBRATION = 0.015  # full scale per rad/s: headroom for the overlapping rings of fast strokes
BRIGHT_SPEED = 8.0  # rad/s at which the bright voice makes up half the mix
WIRE_MAX = 0.35  # wire noise RMS relative to the membrane peak at very high speed
WIRE_SPEED = 4.0  # rad/s at which the wires reach half of WIRE_MAX

SUBTYPES = ("PCM_16", "PCM_24", "FLOAT")
RATE_RANGE = (8000, 384000)
BLOCK_SAMPLES = 1 << 18  # about 6 s at 44.1 kHz per write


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
class _Voice:
    """Tone templates at PHASES sub-sample offsets (rows, PHASES, L); wires (WIRE_VARIANTS, Ln)."""

    tone: np.ndarray
    wires: np.ndarray | None  # envelope · unit-RMS band-passed noise

    @property
    def length(self) -> int:
        return self.tone.shape[-1]


def _exponentials(poles: np.ndarray, length: int, rate: int) -> tuple[np.ndarray, np.ndarray]:
    """exp(s·t) on t = (n + j/PHASES)/rate split as phase (PHASES, M) and base (M, L) factors."""
    phase = np.exp(np.outer(np.arange(PHASES) / PHASES / rate, poles))
    base = np.exp(np.outer(poles, np.arange(length) / rate))
    return phase, base


def _taper(length: int) -> np.ndarray:
    fade = max(1, int(length * TAPER_FRACTION))
    window = np.ones(length)
    window[-fade:] = 0.5 * (1 + np.cos(np.linspace(0, np.pi, fade)))
    return window


def ring_seconds(snares: bool = True) -> float:
    """How long one impact rings (s): until the slowest mode has fallen by TAIL_DB."""
    return DECAY_S * (1.0 if snares else SNARES_OFF_DECAY) * TAIL_DB / 20 * math.log(10)


def _modes(rate: int, snares: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mode frequencies (Hz), 1/e times (s) and (2, M) gains, below 0.45 · rate."""
    decay = DECAY_S * (1.0 if snares else SNARES_OFF_DECAY)
    ratios = np.asarray(MODE_RATIOS)
    freqs = np.concatenate([FUNDAMENTAL_HZ * ratios, [c[0] for c in CLICK_MODES]])
    taus = np.concatenate([decay / ratios**DECAY_EXPONENT, [c[1] for c in CLICK_MODES]])
    gains = np.array(
        [
            list(DARK_GAINS) + [c[2] for c in CLICK_MODES],
            list(BRIGHT_GAINS) + [c[3] for c in CLICK_MODES],
        ]
    )
    keep = freqs < 0.45 * rate
    return freqs[keep], taus[keep], gains[:, keep]


@functools.lru_cache(maxsize=4)
def _tone_templates(rate: int, snares: bool) -> np.ndarray:
    """Dark and bright modal templates, (2, PHASES, L) float32, each peaking at 1."""
    freqs, taus, gains = _modes(rate, snares)
    length = int(math.ceil(ring_seconds(snares) * rate))
    phase, base = _exponentials(-1 / taus + 2j * np.pi * freqs, length, rate)
    taper = _taper(length).astype(np.float32)
    tones = np.empty((len(gains), PHASES, length), dtype=np.float32)
    for tone, g in zip(tones, gains, strict=True):
        weighted = base * g[:, None]
        # Im(phase·base) = Re(phase)·Im(base) + Im(phase)·Re(base): exact shifted sines.
        np.matmul(phase.real.astype(np.float32), weighted.imag.astype(np.float32), out=tone)
        tone += phase.imag.astype(np.float32) @ weighted.real.astype(np.float32)
        tone *= taper
        tone /= np.abs(tone[0]).max()
    return tones


def _wire_envelope(rate: int) -> np.ndarray:
    """(1 − e^(−t/attack))·e^(−t/decay) on the sample grid, (Ln,), peak 1, tapered."""
    t = np.arange(int(math.ceil(WIRE_DECAY_S * TAIL_DB / 20 * math.log(10) * rate))) / rate
    envelope = -np.expm1(-t / WIRE_ATTACK_S) * np.exp(-t / WIRE_DECAY_S) * _taper(len(t))
    return envelope / envelope.max()


@functools.lru_cache(maxsize=4)
def _wires(rate: int, seed: int) -> np.ndarray:
    """WIRE_VARIANTS seeded noise bursts, (WIRE_VARIANTS, Ln) float32.

    Each row is white noise band-passed circularly (so it stays stationary to
    the end), scaled to unit RMS, under the wire envelope.
    """
    envelope = _wire_envelope(rate)
    n = len(envelope)
    rng = np.random.default_rng(seed)
    spectrum = np.fft.rfft(rng.standard_normal((WIRE_VARIANTS, n)), axis=1)
    freqs = np.fft.rfftfreq(n, 1 / rate)
    lo, hi = WIRE_BAND_HZ
    # Second-order Butterworth-like skirts on both sides of the band.
    band = 1 / np.sqrt(1 + (lo / np.maximum(freqs, 1e-9)) ** 4) / np.sqrt(1 + (freqs / hi) ** 4)
    noise = np.fft.irfft(spectrum * band, n, axis=1)
    noise /= np.sqrt(np.mean(noise**2, axis=1, keepdims=True))
    return (noise * envelope).astype(np.float32)


def _synth_voice(rate: int, snares: bool, seed: int) -> _Voice:
    return _Voice(_tone_templates(rate, snares), _wires(rate, seed) if snares else None)


def _fractional_shifts(signal: np.ndarray) -> np.ndarray:
    """A sample at PHASES band-limited sub-sample delays, (PHASES, n + 1) float32."""
    n = len(signal) + 1
    size = 1 << int(math.ceil(math.log2(2 * n)))  # zero padding keeps the shift from wrapping
    spectrum = np.fft.rfft(signal, size)
    k = np.fft.rfftfreq(size)  # cycles per sample
    # Phase j evaluates the sample j/PHASES of a sample *earlier*, like the synth templates.
    shifts = np.exp(2j * np.pi * np.outer(np.arange(PHASES) / PHASES, k))
    shifted = np.fft.irfft(spectrum[None, :] * shifts, size, axis=1)[:, :n]
    return shifted.astype(np.float32)


def load_sample(sample, sample_rate: int) -> np.ndarray:
    """A user's one-shot (WAV path or 1-D array at ``sample_rate``) as mono, peak 1."""
    if isinstance(sample, (str, os.PathLike)):
        try:
            data, rate = sf.read(os.fspath(sample), dtype="float64", always_2d=True)
        except (OSError, RuntimeError, sf.LibsndfileError) as error:
            raise ParameterError(
                f"cannot read audio sample {os.fspath(sample)!r}: {error}"
            ) from None
        data = data.mean(axis=1)
        if rate != sample_rate:
            from scipy.signal import resample_poly

            g = math.gcd(rate, sample_rate)
            data = resample_poly(data, sample_rate // g, rate // g)
    else:
        data = np.asarray(sample, dtype=float)
        if data.ndim != 1:
            raise ParameterError(f"an audio sample array must be 1-D, got shape {data.shape}")
    peak = np.abs(data).max() if data.size else 0.0
    if not (np.isfinite(peak) and peak > 0):
        raise ParameterError("the audio sample is silent or not finite")
    return data / peak


def _voice(sample_rate: int, snares: bool, sample, seed: int) -> _Voice:
    if sample is not None:
        return _Voice(_fractional_shifts(load_sample(sample, sample_rate))[None], None)
    return _synth_voice(sample_rate, snares, seed)


@dataclass(frozen=True)
class _Plan:
    """Per impact, sorted by start sample: start, phase, and the voice's mix gains."""

    start: np.ndarray  # (k,) int64 first sample touched
    phase: np.ndarray  # (k,) int64 template row
    gains: np.ndarray  # (k, tone rows) float32
    wire_gain: np.ndarray  # (k,) float32
    wire_variant: np.ndarray  # (k,) int64 row of _Voice.wires


def _plan(times: np.ndarray, speeds: np.ndarray, voice: _Voice, rate: int, seed: int) -> _Plan:
    ticks = np.round(times * rate * PHASES).astype(np.int64)  # in 1/PHASES samples
    start = -(-ticks // PHASES)
    phase = start * PHASES - ticks
    amp = CALIBRATION * speeds
    if voice.tone.shape[0] == 1:
        gains = amp[:, None]
    else:
        bright = speeds / (speeds + BRIGHT_SPEED)
        gains = np.stack([amp * (1 - bright), amp * bright], axis=1)
    wire_gain = amp * WIRE_MAX * speeds / (speeds + WIRE_SPEED)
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


def _render_block(voice: _Voice, plan: _Plan, b0: int, b1: int) -> np.ndarray:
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


def _check(times, speeds, duration, sample_rate: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Validated (k,) times and speeds and the total number of samples."""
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
    times, speeds, total = _check(times, speeds, duration, sample_rate)
    voice = _voice(int(sample_rate), bool(snares), sample, seed)
    audible = speeds > 0
    return voice, _plan(times[audible], speeds[audible], voice, int(sample_rate), seed), total


def _warn_clipping(clipped: int, peak: float) -> None:
    if clipped:
        warnings.warn(
            f"onset audio exceeds full scale in {clipped} samples (peak {peak:.2f}); "
            "PCM output is clipped at +/-1",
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
    _warn_clipping(int(np.count_nonzero(np.abs(out) > 1)), peak)
    return out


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
    if isinstance(target, (str, os.PathLike)):
        with atomic_path(target) as tmp:
            report = _write_blocks(
                tmp, voice, plan, total, sample_rate, subtype, block_samples, progress
            )
    else:
        report = _write_blocks(
            target, voice, plan, total, sample_rate, subtype, block_samples, progress
        )
    _warn_clipping(report.clipped, report.peak)
    return report


def _write_blocks(target, voice, plan, total, rate, subtype, block, progress) -> AudioReport:
    peak, clipped = 0.0, 0
    with sf.SoundFile(target, "w", samplerate=rate, channels=1, subtype=subtype, format="WAV") as f:
        for b0 in range(0, total, block):
            out = _render_block(voice, plan, b0, min(b0 + block, total))
            level = np.abs(out)
            peak = max(peak, float(level.max()))
            over = int(np.count_nonzero(level > 1))
            if over and subtype != "FLOAT":
                np.clip(out, -1, 1, out=out)
            clipped += over
            f.write(out)
            if progress is not None:
                progress(min(b0 + block, total) / total)
    return AudioReport(total, rate, peak, clipped)


def _terminal_progress(fraction: float) -> None:
    print(
        f"\rdrumc: audio {100 * fraction:3.0f} %",
        end="\n" if fraction >= 1 else "",
        file=sys.stderr,
    )


@register("audio", ".wav", "synthesized snare audio of the impacts (WAV)")
def write(stream, path, options: dict) -> None:
    """Options: audio_rate (44100), audio_format ("PCM_16"), seed (0), snares (True), sample."""
    rate = options.get("audio_rate", 44100)
    times = np.array([o.time for o in stream.onsets], dtype=float)
    speeds = np.array([o.speed for o in stream.onsets], dtype=float)
    # Let the last impact ring out instead of cutting it at the stream's end.
    ring = ring_seconds(bool(options.get("snares", True)))
    duration = max(stream.duration, float(times.max()) + ring if len(times) else 0.0, 1 / rate)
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
