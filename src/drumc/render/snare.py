"""The snare voice behind the onset audio: modal templates, wire noise, user samples.

A voice is a set of templates the mixer scales and adds at every impact.
The synthesized one holds two modal templates ("dark" and "bright"): sums of
exponentially decaying modes of an ideal circular membrane plus a short stick
click, each precomputed at PHASES sub-sample offsets of its analytic formula
so an onset can be placed to 1/PHASES of a sample without an interpolation
filter; and WIRE_VARIANTS seeded bursts of band-passed noise for the snare
wires.  A user's sample becomes one template at PHASES band-limited delays.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass

import numpy as np
import soundfile as sf

from ..errors import ParameterError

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
GEMM_COLUMNS = 512  # template columns per matrix product (see tone_templates)


@dataclass(frozen=True)
class Voice:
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
def tone_templates(rate: int, snares: bool) -> np.ndarray:
    """Dark and bright modal templates, (2, PHASES, L) float32, each peaking at 1."""
    freqs, taus, gains = _modes(rate, snares)
    return modal_templates(freqs, taus, gains, int(math.ceil(ring_seconds(snares) * rate)), rate)


def modal_templates(
    freqs: np.ndarray, taus: np.ndarray, gains: np.ndarray, length: int, rate: int
) -> np.ndarray:
    """Decaying sines (M,) Hz and 1/e times s, weighted by each row of ``gains`` (R, M):
    (R, PHASES, length) float32 templates, each peaking at 1, tapered at the end."""
    phase, base = _exponentials(-1 / taus + 2j * np.pi * freqs, length, rate)
    taper = _taper(length).astype(np.float32)
    tones = np.empty((len(gains), PHASES, length), dtype=np.float32)
    re, im = phase.real.astype(np.float32), phase.imag.astype(np.float32)
    for tone, g in zip(tones, gains, strict=True):
        weighted = base * g[:, None]
        w_re, w_im = weighted.real.astype(np.float32), weighted.imag.astype(np.float32)
        # Im(phase·base) = Re(phase)·Im(base) + Im(phase)·Re(base): exact shifted sines.
        # In column chunks small enough that BLAS stays on one thread: its thread
        # start-up cost 3-10x the product itself (same values either way).
        for c in range(0, length, GEMM_COLUMNS):
            cols = slice(c, c + GEMM_COLUMNS)
            np.matmul(re, w_im[:, cols], out=tone[:, cols])
            tone[:, cols] += im @ w_re[:, cols]
        tone *= taper
        tone /= np.abs(tone[0]).max()
    return tones


def _wire_envelope(rate: int, attack: float = WIRE_ATTACK_S, decay: float = WIRE_DECAY_S):
    """(1 − e^(−t/attack))·e^(−t/decay) on the sample grid, (Ln,), peak 1, tapered."""
    t = np.arange(int(math.ceil(decay * TAIL_DB / 20 * math.log(10) * rate))) / rate
    envelope = -np.expm1(-t / attack) * np.exp(-t / decay) * _taper(len(t))
    return envelope / envelope.max()


@functools.lru_cache(maxsize=4)
def wires(rate: int, seed: int) -> np.ndarray:
    """WIRE_VARIANTS seeded noise bursts, (WIRE_VARIANTS, Ln) float32.

    Each row is white noise band-passed circularly (so it stays stationary to
    the end), scaled to unit RMS, under the wire envelope.
    """
    return noise_bursts(rate, seed, WIRE_BAND_HZ, WIRE_ATTACK_S, WIRE_DECAY_S)


def noise_bursts(rate: int, seed: int, band_hz, attack: float, decay: float) -> np.ndarray:
    """WIRE_VARIANTS seeded bursts of noise band-passed to ``band_hz`` under an
    attack/decay envelope, (WIRE_VARIANTS, Ln) float32 (see ``wires``)."""
    envelope = _wire_envelope(rate, attack, decay)
    n = len(envelope)
    rng = np.random.default_rng(seed)
    spectrum = np.fft.rfft(rng.standard_normal((WIRE_VARIANTS, n)), axis=1)
    freqs = np.fft.rfftfreq(n, 1 / rate)
    lo, hi = band_hz
    # Second-order Butterworth-like skirts on both sides of the band.
    band = 1 / np.sqrt(1 + (lo / np.maximum(freqs, 1e-9)) ** 4) / np.sqrt(1 + (freqs / hi) ** 4)
    noise = np.fft.irfft(spectrum * band, n, axis=1)
    noise /= np.sqrt(np.mean(noise**2, axis=1, keepdims=True))
    return (noise * envelope).astype(np.float32)


def synth_voice(rate: int, snares: bool, seed: int) -> Voice:
    return Voice(tone_templates(rate, snares), wires(rate, seed) if snares else None)


def fractional_shifts(signal: np.ndarray) -> np.ndarray:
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


def voice(sample_rate: int, snares: bool, sample, seed: int) -> Voice:
    if sample is not None:
        return Voice(fractional_shifts(load_sample(sample, sample_rate))[None], None)
    return synth_voice(sample_rate, snares, seed)
