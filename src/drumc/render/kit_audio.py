"""The kit's audio: every drum's impacts in its own voice, mixed block by block.

One plan per drum (its impacts, sorted, with their gains: louder and brighter
with speed, as for the snare), one voice per drum (``drumc.render.voices``);
each block of the file is the sum of every drum's block, so memory stays
bounded by the block and the templates, whatever the length of the piece.
"""

from __future__ import annotations

import concurrent.futures
from collections.abc import Callable

import numpy as np

from ..errors import ParameterError
from ..kit import Kit
from ..stream import MotorStream
from .audio import (
    BLOCK_SAMPLES,
    SUBTYPES,
    _check,
    _plan,
    _render_block,
    _terminal_progress,
    write_rendered,
)
from .voices import kit_voice, noise_level


def write_kit(stream: MotorStream, path, options: dict, kit: Kit) -> None:
    """The kit-wide WAV of ``stream``'s impacts, each in its drum's voice."""
    subtype = options.get("audio_format", "PCM_16")
    if subtype not in SUBTYPES:
        raise ParameterError(f"audio format must be one of {', '.join(SUBTYPES)}, got {subtype!r}")
    render, total, rate = kit_renderer(stream, options, kit)
    progress = _terminal_progress if options.get("progress") and total > 60 * rate else None
    write_rendered(path, render, total, rate, subtype, BLOCK_SAMPLES, progress)


def kit_renderer(
    stream: MotorStream, options: dict, kit: Kit
) -> tuple[Callable[[int, int], np.ndarray], int, int]:
    """(``render(b0, b1)`` → the kit's samples [b0, b1), total samples, rate): for the WAV,
    and for ``drumc play --audio``, which plays the blocks as they are rendered."""
    rate = options.get("audio_rate", 44100)
    seed = options.get("seed", 0)
    # The onset columns, not Onset objects: a long piece has tens of thousands.
    onsets = stream.onsets
    times, speeds = onsets.times, onsets.speeds
    owner_drums = np.array([owner[3] or "" for owner in onsets.owners] or [""], dtype=object)
    drums = owner_drums[onsets.owner] if len(onsets) else np.array([], dtype=object)
    present = list(dict.fromkeys(drums.tolist()))
    # The voices' templates on two threads (their matrix products release the GIL).
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        names = sorted({kit.sound(d).voice for d in present})
        voices = pool.map(lambda n: kit_voice(n, int(rate), int(seed)), names)
        built = dict(zip(names, voices, strict=True))
    parts = []
    for drum in present:
        name = kit.sound(drum).voice
        pick = (drums == drum) & (speeds > 0)
        voice = built[name]
        level = noise_level(name)
        plan = _plan(times[pick], speeds[pick], voice, int(rate), seed, *([level] if level else []))
        parts.append((voice, plan))
    ring = max((v.length for v, _ in parts), default=0) / rate
    duration = max(stream.duration, float(times.max()) + ring if len(times) else 0.0, 1 / rate)
    _, _, total = _check(times, speeds, duration, rate, seed)

    def render(b0: int, b1: int) -> np.ndarray:
        out = np.zeros(b1 - b0, dtype=np.float32)
        for voice, plan in parts:
            out += _render_block(voice, plan, b0, b1)
        return out

    return render, total, int(rate)
