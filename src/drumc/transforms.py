"""The thesis's stroke transforms (5.2.1): stretch, change_range, reverse.

Each is a pure function ``StrokeResult -> StrokeResult``; the impact list is
transformed together with the angles, so onsets stay consistent with the
samples the arm plays.

Stretching re-samples the *impact structure*, not just the samples: every
impact is a corner of the trajectory at the drumhead, lying between samples.
The trajectory is cut at the impacts into flight segments, each segment gets
the impact points (t_i, floor) as its end knots, and is interpolated with
monotone PCHIP (Fritsch–Carlson).  On every interval between two knots PCHIP
stays between the two knot values, so the stretched stroke never rings below
the drumhead and never overshoots its peaks, and the corner at each impact
stays sharp instead of being rounded off.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.interpolate import PchipInterpolator

from .errors import ParameterError
from .physics.spec import BounceStroke, OscillatorStroke, StrokeResult

# Stretch factors beyond these would turn a stroke into a single sample or an
# hours-long crawl; both are certainly mistakes in a score.
MIN_STRETCH = 0.01
MAX_STRETCH = 100.0
# Impacts closer than this to a sample replace that sample as the knot.
KNOT_MERGE_S = 1e-9


def stretch(result: StrokeResult, factor: float) -> StrokeResult:
    """Scale a stroke in time by ``factor`` (> 1 slower, < 1 faster).

    The new stroke has ``round(n · factor)`` samples (at least one); sample j
    is the original trajectory at time ``j / (rate · factor)``, held at its
    last value past the original end.  Impact times are multiplied by
    ``factor`` and impact speeds divided by it (the same path, traversed
    ``factor`` times slower).

    Parameters
    ----------
    result : StrokeResult with angles (n,) and k impacts.
    factor : float in [MIN_STRETCH, MAX_STRETCH].

    Returns
    -------
    StrokeResult with angles (round(n·factor),), the same k impacts.
    """
    if not (isinstance(factor, (int, float)) and math.isfinite(factor)):
        raise ParameterError(f"stretch factor must be a finite number, got {factor!r}")
    if not MIN_STRETCH <= factor <= MAX_STRETCH:
        raise ParameterError(
            f"stretch factor must be in [{MIN_STRETCH:g}, {MAX_STRETCH:g}], got {factor:g}"
        )
    if factor == 1.0:
        return result
    n = len(result.angles)
    m = max(1, round(n * factor))
    source_t = np.minimum(np.arange(m) / (result.rate * factor), (n - 1) / result.rate)
    angles = _resample_with_impacts(result, source_t)
    grip = np.interp(source_t, np.arange(n) / result.rate, result.grip)
    return replace(
        result,
        angles=angles,
        grip=grip,
        impact_times=result.impact_times * factor,
        impact_speeds=result.impact_speeds / factor,
        info={**result.info, "stretch": result.info.get("stretch", 1.0) * factor},
    )


def _resample_with_impacts(result: StrokeResult, t: np.ndarray) -> np.ndarray:
    """Evaluate the piecewise-PCHIP trajectory at times ``t`` (m,) s."""
    sample_t = np.arange(len(result.angles)) / result.rate
    if len(sample_t) == 1:
        return np.full(t.shape, result.angles[0])
    impacts = result.impact_times if math.isfinite(result.floor) else np.empty(0)
    impacts = np.clip(impacts, sample_t[0], sample_t[-1])
    bounds = np.concatenate([[sample_t[0]], impacts, [sample_t[-1]]])
    out = np.empty(t.shape)
    for i in range(len(bounds) - 1):
        lo, hi = bounds[i], bounds[i + 1]
        want = (t >= lo) & (t <= hi) if i == len(bounds) - 2 else (t >= lo) & (t < hi)
        if want.any():
            out[want] = _segment(result, sample_t, lo, hi, i > 0, i < len(bounds) - 2)(t[want])
    return out


def _segment(result, sample_t, lo, hi, impact_lo, impact_hi):
    """Interpolant of one flight segment; impact ends are knots at the floor."""
    inside = (sample_t > lo + KNOT_MERGE_S) & (sample_t < hi - KNOT_MERGE_S)
    knots_t, knots_y = [sample_t[inside]], [result.angles[inside]]
    for at_lo, edge, is_impact in ((True, lo, impact_lo), (False, hi, impact_hi)):
        value = result.floor if is_impact else result.angles[int(round(edge * result.rate))]
        if at_lo:
            knots_t.insert(0, [edge])
            knots_y.insert(0, [value])
        else:
            knots_t.append([edge])
            knots_y.append([value])
    kt, ky = np.concatenate(knots_t), np.concatenate(knots_y)
    if len(kt) < 3 or kt[-1] - kt[0] <= KNOT_MERGE_S:
        return lambda x: np.interp(x, kt, ky)
    return PchipInterpolator(kt, ky, extrapolate=True)


def change_range(result: StrokeResult, lo: float, hi: float) -> StrokeResult:
    """Scale and shift a stroke so its floor→peak maps to ``lo``→``hi`` rad.

    The source interval is the stroke's floor (the drumhead angle; the lowest
    sample when the stroke has no floor, e.g. a preparation) up to its highest
    sample.  Angles become ``lo + (θ − floor) · s`` with
    ``s = (hi − lo) / (peak − floor)``; impact speeds are multiplied by ``s``
    (the same motion at ``s`` times the amplitude), impact times are kept.
    The stroke's ``floor`` stays the physical drumhead angle, so a ``lo``
    below it is caught by the safety check rather than silently accepted.

    Parameters
    ----------
    result : StrokeResult with angles (n,).
    lo, hi : float, rad, lo < hi.
    """
    for name, value in (("range lo", lo), ("range hi", hi)):
        if not (isinstance(value, (int, float)) and math.isfinite(value)):
            raise ParameterError(f"{name} must be a finite angle in rad, got {value!r}")
    if not lo < hi:
        raise ParameterError(f"range must have lo < hi, got {lo:g}..{hi:g} rad")
    base = result.floor if math.isfinite(result.floor) else float(result.angles.min())
    peak = float(result.angles.max())
    if peak - base <= 0:
        raise ParameterError(
            "range cannot rescale a stroke that never leaves its lowest angle "
            f"({base:g} rad); give it a different start angle or drop the range"
        )
    scale = (hi - lo) / (peak - base)
    return replace(
        result,
        angles=lo + (result.angles - base) * scale,
        impact_speeds=result.impact_speeds * scale,
        info={**result.info, "range": (lo, hi)},
    )


def restitution(result: StrokeResult) -> float:
    """The coefficient of restitution c of the stroke's drumhead (1 if it has none)."""
    spec = result.spec
    if isinstance(spec, BounceStroke):
        return spec.drum.restitution
    if isinstance(spec, OscillatorStroke):
        return spec.restitution
    return 1.0


def reverse(result: StrokeResult) -> StrokeResult:
    """Retrograde: play the stroke backwards in time.

    Sample i becomes sample n−1−i, so an impact at t moves to ``T − t`` with
    ``T = (n − 1) / rate``, the time of the last sample.  In the reversed
    motion the stick *arrives* at the head with the speed it *left* with in
    the original, the rebound speed ``c · ω_before`` (Eq. 17), so each
    reversed impact speed is the original speed times the restitution c.
    A decaying bounce thus becomes a crescendo of ever louder, wider hits.

    Parameters
    ----------
    result : StrokeResult with angles (n,) and k impacts.
    """
    end = (len(result.angles) - 1) / result.rate
    return replace(
        result,
        angles=result.angles[::-1].copy(),
        grip=result.grip[::-1].copy(),
        impact_times=(end - result.impact_times)[::-1].copy(),
        impact_speeds=(result.impact_speeds * restitution(result))[::-1].copy(),
        info={**result.info, "reversed": not result.info.get("reversed", False)},
    )
