"""The kit's voices: one synthesized sound per kind of drum, on the snare's machinery.

Every voice is modal (``snare.modal_templates``): decaying sines at
PHASES sub-sample offsets in a dark and a bright mix, plus, for the snare
and the cymbals, seeded band-passed noise (``snare.noise_bursts``).  The
mixer scales them per impact exactly as for the snare (``drumc.render.audio``):
louder with impact speed, the bright mix and the noise growing with it.

- membranes (toms, kick): the circular membrane's mode ratios on a lower
  fundamental, ringing longer; the kick's beater adds a soft thump;
- hi-hat, ride, crash: inharmonic plate modes high up, and noise — short for
  the closed hi-hat, longer for the open one, long for the crash, a quiet
  wash under the ride's ping.

Templates end TAIL_DB below their peak, at most MAX_RING_S long (a cymbal
is faded out there), so a long piece still renders block by block in bounded
memory and time.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from ..kit import VOICES
from . import snare
from .snare import Voice

TAIL_DB = 40.0  # voices end this far below their peak (the snare keeps its own 60 dB)
MAX_RING_S = 2.5  # longest template: a crash is faded out by then


@dataclass(frozen=True)
class VoiceSpec:
    """A modal voice: ``ratios`` of ``fundamental`` Hz with dark and bright gains, the
    fundamental's 1/e time ``decay`` s (higher modes: decay / ratio**exponent), and
    optional noise (band Hz, attack s, decay s, level relative to the tone)."""

    fundamental: float
    ratios: tuple[float, ...]
    dark: tuple[float, ...]
    bright: tuple[float, ...]
    decay: float
    exponent: float = 0.7
    noise_band: tuple[float, float] | None = None
    noise_attack: float = 0.001
    noise_decay: float = 0.05
    noise_level: float = 0.0

    def ring_seconds(self) -> float:
        slowest = max(self.decay, self.noise_decay if self.noise_band else 0.0)
        return min(slowest * TAIL_DB / 20 * math.log(10), MAX_RING_S)


MEMBRANE = snare.MODE_RATIOS[:8]
PLATE = (1.0, 1.47, 1.98, 2.53, 3.11, 3.73, 4.41, 5.12, 5.86, 6.67)  # inharmonic, cymbal-like

# The closed hi-hat, which the open one rings on from.
HIHAT_CLOSED = VoiceSpec(
    3100.0,
    PLATE[:6],
    (0.6, 0.5, 0.4, 0.3, 0.2, 0.15),
    (1, 0.9, 0.8, 0.7, 0.6, 0.5),
    decay=0.035,
    exponent=0.2,
    noise_band=(6000.0, 16000.0),
    noise_decay=0.03,
    noise_level=0.9,
)


# The table every drum's ``voice=`` names (drumc.kit.VOICES); "snare" is drumc.render.snare.
SPECS: dict[str, VoiceSpec] = {
    "tom": VoiceSpec(
        140.0,
        MEMBRANE,
        (1, 0.5, 0.3, 0.2, 0.1, 0.08, 0.05, 0.04),
        (1, 0.7, 0.55, 0.45, 0.35, 0.3, 0.25, 0.2),
        decay=0.30,
    ),
    "floor_tom": VoiceSpec(
        88.0,
        MEMBRANE,
        (1, 0.45, 0.25, 0.15, 0.08, 0.05, 0.04, 0.03),
        (1, 0.65, 0.5, 0.4, 0.3, 0.25, 0.2, 0.15),
        decay=0.45,
    ),
    "kick": VoiceSpec(
        52.0,
        MEMBRANE[:4],
        (1, 0.25, 0.1, 0.05),
        (1, 0.45, 0.3, 0.2),
        decay=0.22,
        exponent=1.0,
        noise_band=(40.0, 300.0),
        noise_decay=0.012,
        noise_level=0.1,
    ),
    "hihat_closed": HIHAT_CLOSED,
    # The same cymbals let ring: a longer decay and a little more low noise.
    "hihat_open": replace(
        HIHAT_CLOSED, decay=0.35, noise_band=(5000.0, 16000.0), noise_decay=0.3, noise_level=0.8
    ),
    "ride": VoiceSpec(
        430.0,
        PLATE,
        (1, 0.6, 0.45, 0.35, 0.3, 0.25, 0.2, 0.15, 0.12, 0.1),
        (1, 0.8, 0.7, 0.6, 0.55, 0.5, 0.45, 0.4, 0.35, 0.3),
        decay=0.9,
        exponent=0.3,
        noise_band=(4000.0, 12000.0),
        noise_decay=0.5,
        noise_level=0.15,
    ),
    "crash": VoiceSpec(
        320.0,
        PLATE,
        (0.8, 0.7, 0.6, 0.55, 0.5, 0.45, 0.4, 0.35, 0.3, 0.25),
        (1, 1, 0.9, 0.85, 0.8, 0.75, 0.7, 0.65, 0.6, 0.55),
        decay=0.7,
        exponent=0.4,
        noise_band=(2500.0, 14000.0),
        noise_attack=0.002,
        noise_decay=0.6,
        noise_level=0.7,
    ),
}


def noise_level(name: str) -> float | None:
    """The noise level of voice ``name`` relative to its tone; None: the snare's wires."""
    return None if name == "snare" else SPECS[name].noise_level


@functools.lru_cache(maxsize=16)
def kit_voice(name: str, rate: int, seed: int) -> Voice:
    """The templates of voice ``name`` (one of drumc.kit.VOICES) at ``rate`` Hz."""
    if name not in VOICES:
        raise KeyError(name)
    if name == "snare":
        return snare.synth_voice(rate, True, seed)
    spec = SPECS[name]
    ratios = np.asarray(spec.ratios)
    freqs = spec.fundamental * ratios
    taus = spec.decay / ratios**spec.exponent
    gains = np.array([spec.dark, spec.bright], dtype=float)
    keep = freqs < 0.45 * rate
    length = int(math.ceil(spec.ring_seconds() * rate))
    tone = snare.modal_templates(freqs[keep], taus[keep], gains[:, keep], length, rate)
    noise = None
    if spec.noise_band is not None:
        hi = min(spec.noise_band[1], 0.45 * rate)
        band = (min(spec.noise_band[0], hi / 2), hi)
        noise = snare.noise_bursts(rate, seed, band, spec.noise_attack, spec.noise_decay)
        noise = noise[:, :length]
    return Voice(tone, noise)
