"""Test recordings of one bounce stroke, made independently of drumc's renderer.

The impact times and speeds come from the closed-form solution of the bounce
model under constant forcing (``drumc.physics.exact``: a quadrature of the
first integral, not the engine's event-located integrator), and the sound of
each impact from a small synthesizer of its own, unlike ``drumc.render.audio``:
a pair of damped sines (the head's first two modes, random phases) and a
short decaying noise burst (the stick's click), each starting with a 0.2 ms
raised-cosine attack and placed at the exact impact time (continuous-time
envelopes, so onsets fall between samples), amplitude proportional to the
impact speed.  White noise is added at a given SNR (signal power measured
over the stroke, first impact to last ring), after ``silence`` seconds of
noise alone, and the stroke starts ``latency`` seconds after that.

Used by ``bench/fit.py`` and ``tests/test_fit_accuracy.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drumc.physics.exact import exact_impacts
from drumc.physics.stick import MINIBALL, SNARE, STANDARD_GRAVITY

RATE = 44100
MODES = ((187.0, 0.045), (331.0, 0.030))  # (Hz, 1/e decay s) of the two head modes
CLICK_DECAY = 0.004  # s, the stick click's noise burst
CLICK_SHARE = 0.5  # click amplitude relative to the modes
ATTACK = 0.0002  # s, raised-cosine attack of every voice
VOICE_SECONDS = 0.35  # each impact is synthesized over this span
QUIETEST = 1e-3  # impacts are synthesized down to this speed relative to the first


@dataclass(frozen=True)
class Truth:
    """Ground truth of one synthetic recording (times in the recording's clock)."""

    restitution: float
    grip: float
    theta0: float
    latency: float  # s from the trigger (the end of the silence) to the stroke's start
    silence: float  # s of noise alone before the trigger
    impact_times: np.ndarray  # (k,) s, recording clock
    impact_speeds: np.ndarray  # (k,) rad/s


def exact_stroke(restitution: float, grip: float, theta0: float, count: int):
    """First ``count`` impact times (s, stroke clock) and speeds of a drop from rest."""
    alpha, beta = MINIBALL.gains
    accel = alpha * STANDARD_GRAVITY + beta * grip
    floor = SNARE.theta_max(MINIBALL)
    return exact_impacts(accel, theta0, 0.0, floor, restitution, count)


def _voice(u: np.ndarray, amplitude: float, rng: np.random.Generator) -> np.ndarray:
    """One impact sampled at times ``u`` (s) after it (u < 0 is silent)."""
    on = u >= 0
    uu = np.where(on, u, 0.0)
    attack = np.where(uu < ATTACK, 0.5 - 0.5 * np.cos(np.pi * uu / ATTACK), 1.0)
    out = np.zeros_like(u)
    for freq, decay in MODES:
        phase = rng.uniform(0, 2 * np.pi)
        out += np.sin(2 * np.pi * freq * uu + phase) * np.exp(-uu / decay)
    out += CLICK_SHARE * rng.standard_normal(len(u)) * np.exp(-uu / CLICK_DECAY)
    return np.where(on, amplitude * attack * out, 0.0)


def render(times: np.ndarray, speeds: np.ndarray, duration: float, rng, gain=0.05) -> np.ndarray:
    """The clean recording, (ceil(duration · RATE),) float64."""
    n = int(math.ceil(duration * RATE))
    out = np.zeros(n)
    span = int(VOICE_SECONDS * RATE)
    for t, v in zip(times, speeds, strict=True):
        start = int(math.floor(t * RATE))
        idx = np.arange(start, min(start + span, n))
        out[idx] += _voice(idx / RATE - t, gain * v, rng)
    return out


def add_noise(clean: np.ndarray, first: float, last: float, snr_db: float, rng) -> np.ndarray:
    """``clean`` plus white noise at ``snr_db`` below its power over [first, last + ring]."""
    lo, hi = int(first * RATE), min(len(clean), int((last + 0.1) * RATE))
    power = float(np.mean(clean[lo:hi] ** 2))
    sigma = math.sqrt(power / 10 ** (snr_db / 10))
    return clean + sigma * rng.standard_normal(len(clean))


def recording(
    restitution: float,
    grip: float,
    theta0: float,
    *,
    bounces: int = 22,
    snr_db: float = 30.0,
    seed: int = 0,
    latency: float | None = None,
    silence: float | None = None,
    clicks: tuple[float, ...] = (),
) -> tuple[np.ndarray, Truth]:
    """A noisy recording of one stroke and its ground truth; latency and silence drawn
    from ``seed`` (0–50 ms, 0.2–0.8 s) unless given.  ``clicks``: times (s after the
    first impact) of extra knocks, as loud as the first impact, that are not the stroke."""
    rng = np.random.default_rng(seed)
    latency = rng.uniform(0.0, 0.05) if latency is None else latency
    silence = rng.uniform(0.2, 0.8) if silence is None else silence
    # Bounces quieter than QUIETEST of the first are far below any noise floor (and
    # the quadrature of such tiny flights loses its precision).
    count = min(bounces, 1 + int(math.log(QUIETEST) / math.log(restitution)))
    times, speeds = exact_stroke(restitution, grip, theta0, count)
    times = times + silence + latency
    clean = render(times, speeds, times[-1] + 0.5, rng)
    if clicks:
        knocks = np.asarray(clicks) + times[0]
        clean += render(knocks, np.full(len(knocks), speeds[0]), len(clean) / RATE, rng)
    noisy = add_noise(clean, times[0], times[-1], snr_db, rng)
    truth = Truth(restitution, grip, theta0, latency, silence, times, speeds)
    return noisy.astype(np.float32), truth
