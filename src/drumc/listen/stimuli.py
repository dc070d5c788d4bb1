"""Audio of a plan's stimuli: read the recordings, render drumc's sides, match levels.

Everything here happens in memory, before the export writes anything, so a
bad recording or an impossible level fails the whole export cleanly.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import soundfile as sf

from ..errors import DrumcError, raise_collected
from .plan import Pair, Plan, Source
from .render import render_source

# BS.1770 gates 400 ms blocks; shorter stimuli have no integrated loudness.
MIN_LOUDNESS_SECONDS = 0.4
TRIM_FADE_SECONDS = 0.01  # a cut stimulus ends with this fade, not a click


@dataclass(frozen=True, eq=False)
class Stimulus:
    """audio: (n, channels) float64, level-matched; ``gain_db`` was applied."""

    pair: str
    side: str  # "human" | "robot"
    audio: np.ndarray
    source: str
    gain_db: float
    loudness_lufs: float | None  # after the gain; None under the "gain" rule (not measured)


def build_stimuli(plan: Plan) -> dict[tuple[str, str], Stimulus]:
    """All 2 × len(plan.pairs) stimuli, keyed by (pair id, side)."""
    errors: list[DrumcError] = []
    recorded = {}
    for pair in plan.pairs:
        for side in ("human", "robot"):
            source = getattr(pair, side)
            if source.kind == "wav":
                audio = _read_wav(source, plan, pair, side, errors)
                if audio is not None:
                    recorded[pair.id, side] = audio
    channels = {a.shape[1] for a in recorded.values()}
    if len(channels) > 1:
        errors.append(
            DrumcError(
                f"the recordings mix channel counts {sorted(channels)}; use all mono or all stereo"
            )
        )
    raise_collected(errors)
    raw = _with_renderings(plan, recorded, max(channels, default=1), errors)
    raise_collected(errors)
    stimuli = {k: _level_match(k, a, plan, errors) for k, a in raw.items()}
    raise_collected(errors)
    return {k: s for k, s in stimuli.items() if s is not None}  # None only with an error


def _read_wav(source: Source, plan: Plan, pair: Pair, side: str, errors) -> np.ndarray | None:
    try:
        audio, rate = sf.read(str(source.path), dtype="float64", always_2d=True)
    except (sf.LibsndfileError, RuntimeError, OSError) as exc:
        errors.append(
            DrumcError(f"pair {pair.id!r} {side}: cannot read {source.path}: {exc}", pair.span)
        )
        return None
    if rate != plan.sample_rate:
        errors.append(
            DrumcError(
                f"pair {pair.id!r} {side}: {source.path} is {rate} Hz, the plan's sample_rate is "
                f"{plan.sample_rate} Hz (resample it first; drumc does not resample references)",
                pair.span,
            )
        )
        return None
    if len(audio) == 0:
        errors.append(DrumcError(f"pair {pair.id!r} {side}: {source.path} is empty", pair.span))
        return None
    return audio


def _with_renderings(plan: Plan, recorded: dict, channels: int, errors) -> dict:
    out = {}
    for pair in plan.pairs:
        for side, other in (("human", "robot"), ("robot", "human")):
            if (pair.id, side) in recorded:
                out[pair.id, side] = recorded[pair.id, side]
                continue
            partner = recorded.get((pair.id, other))
            length = plan.duration or (None if partner is None else len(partner) / plan.sample_rate)
            try:
                mono = render_source(getattr(pair, side), plan.sample_rate, length)
            except DrumcError as exc:
                errors.append(
                    DrumcError(
                        f"pair {pair.id!r} {side}: {exc.message}", exc.span or pair.span, exc.hint
                    )
                )
                continue
            out[pair.id, side] = np.repeat(mono[:, None].astype(np.float64), channels, axis=1)
    if plan.duration is not None:
        out = {
            k: _fit(a, round(plan.duration * plan.sample_rate), plan.sample_rate)
            for k, a in out.items()
        }
    return out


def _fit(audio: np.ndarray, length: int, rate: int) -> np.ndarray:
    """Trim (with a short fade-out) or zero-pad (n, c) audio to ``length`` frames."""
    if len(audio) < length:
        return np.pad(audio, ((0, length - len(audio)), (0, 0)))
    out = audio[:length].copy()
    fade = min(length, round(TRIM_FADE_SECONDS * rate))
    if len(audio) > length and fade:
        out[-fade:] *= np.linspace(1.0, 0.0, fade)[:, None]
    return out


def _level_match(key, audio: np.ndarray, plan: Plan, errors) -> Stimulus | None:
    pair, side = key
    entry = next(p for p in plan.pairs if p.id == pair)
    source = getattr(entry, side).describe()
    level = plan.level
    loudness = _loudness(audio, plan.sample_rate) if level.rule == "loudness" else None
    if level.rule == "loudness":
        if loudness is None or not np.isfinite(loudness):
            errors.append(
                DrumcError(
                    f"pair {pair!r} {side}: no measurable loudness ({source} is silent or shorter "
                    f"than {MIN_LOUDNESS_SECONDS} s)",
                    entry.span,
                )
            )
            return None
        gain_db = level.target_lufs - loudness
    else:
        gain_db = level.gain_db
    out = audio * 10 ** (gain_db / 20)
    peak = float(np.max(np.abs(out)))
    peak_db = 20 * np.log10(peak) if peak > 0 else -np.inf
    if peak_db > level.peak_dbfs:
        errors.append(
            DrumcError(
                f"pair {pair!r} {side}: peak {peak_db:+.1f} dBFS after {gain_db:+.1f} dB gain "
                f"exceeds peak_dbfs {level.peak_dbfs:+.1f}; lower the target by "
                f"{peak_db - level.peak_dbfs:.1f} dB or more"
            )
        )
        return None
    after = None if loudness is None else loudness + gain_db
    return Stimulus(pair, side, out, source, float(gain_db), after)


def _loudness(audio: np.ndarray, rate: int) -> float | None:
    if len(audio) < MIN_LOUDNESS_SECONDS * rate:
        return None
    try:
        import pyloudnorm
    except ImportError:
        raise DrumcError(
            "level rule 'loudness' needs pyloudnorm: pip install 'drumc[listen]'",
            hint='or use [level] rule = "gain"',
        ) from None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pyloudnorm warns on clipping input; gain follows
        return float(pyloudnorm.Meter(rate).integrated_loudness(audio))
