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

from .errors import ParameterError
from .limits import check_stretch
from .models import model_of
from .physics.spec import StrokeResult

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
    factor : float in [MIN_STRETCH, MAX_STRETCH] (drumc.limits).

    Returns
    -------
    StrokeResult with angles (round(n·factor),), the same k impacts.
    """
    check_stretch(factor, "stretch factor")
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
        info={
            **_scaled_rebounds(result, 1 / factor),
            "stretch": result.info.get("stretch", 1.0) * factor,
        },
    )


def _resample_with_impacts(result: StrokeResult, t: np.ndarray) -> np.ndarray:
    """Evaluate the piecewise-PCHIP trajectory at times ``t`` (m,) s."""
    if len(result.angles) == 1:
        return np.full(t.shape, result.angles[0])
    x, y, cut = _knots(result)
    left, right = _slopes(x, y, cut)
    i = np.clip(np.searchsorted(x, t, side="right") - 1, 0, len(x) - 2)
    h = x[i + 1] - x[i]
    u = (t - x[i]) / h
    # Cubic Hermite basis on each interval.
    h00, h10 = (1 + 2 * u) * (1 - u) ** 2, u * (1 - u) ** 2
    h01, h11 = u * u * (3 - 2 * u), u * u * (u - 1)
    out = h00 * y[i] + h10 * h * left[i] + h01 * y[i + 1] + h11 * h * right[i]
    # PCHIP stays between its knot values; the clip only removes float round-off.
    return np.clip(out, np.minimum(y[i], y[i + 1]), np.maximum(y[i], y[i + 1]))


def _knots(result: StrokeResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Knot times (K,), values (K,) and impact flags (K,): samples plus impacts at the floor.

    Samples within ``KNOT_MERGE_S`` of an impact give way to it, and impacts
    closer than that to each other count once, so knot times increase strictly.
    """
    sample_t = np.arange(len(result.angles)) / result.rate
    impacts = np.empty(0)
    if math.isfinite(result.floor) and len(result.impact_times):
        impacts = np.clip(result.impact_times, sample_t[0], sample_t[-1])
        impacts = impacts[np.concatenate([[True], np.diff(impacts) > KNOT_MERGE_S])]
    gap = np.full(sample_t.shape, np.inf)
    if impacts.size:
        j = np.clip(np.searchsorted(impacts, sample_t), 1, len(impacts)) - 1
        near = np.minimum(
            np.abs(sample_t - impacts[j]),
            np.abs(sample_t - impacts[np.minimum(j + 1, len(impacts) - 1)]),
        )
        gap = near
    keep = gap > KNOT_MERGE_S
    x = np.concatenate([sample_t[keep], impacts])
    y = np.concatenate([result.angles[keep], np.full(impacts.shape, result.floor)])
    cut = np.concatenate([np.zeros(keep.sum(), dtype=bool), np.ones(impacts.shape, dtype=bool)])
    order = np.argsort(x, kind="stable")
    return x[order], y[order], cut[order]


def _slopes(x: np.ndarray, y: np.ndarray, cut: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """PCHIP slopes at the left and right end of each of the K−1 intervals.

    Fritsch–Carlson (as scipy's PchipInterpolator): the weighted harmonic mean
    of the neighbouring secants inside a flight segment, zero at a local
    extremum, the limited three-point formula at a segment's ends.  Impact
    knots end one segment and start the next, so they get two one-sided slopes.
    """
    h = np.diff(x)
    d = np.diff(y) / h
    k = len(h)
    # Interior slope at knot j (1..K−2) from intervals j−1 and j.
    w1, w2 = 2 * h[1:] + h[:-1], h[1:] + 2 * h[:-1]
    same = (np.sign(d[:-1]) * np.sign(d[1:])) > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        inner = np.where(same, (w1 + w2) / (w1 / d[:-1] + w2 / d[1:]), 0.0)
    starts = np.concatenate([[True], cut[1:-1]])  # interval i starts a segment
    ends = np.concatenate([cut[1:-1], [True]])  # interval i ends a segment
    left = np.concatenate([[0.0], inner])
    right = np.concatenate([inner, [0.0]])
    idx = np.arange(k)
    has_next = (idx + 1 < k) & ~np.concatenate([ends[:-1], [True]])
    has_prev = (idx >= 1) & ~np.concatenate([[True], starts[1:]])
    nxt, prv = np.minimum(idx + 1, k - 1), np.maximum(idx - 1, 0)
    edge_l = np.where(has_next, _edge(h, h[nxt], d, d[nxt]), d)
    edge_r = np.where(has_prev, _edge(h, h[prv], d, d[prv]), d)
    return np.where(starts, edge_l, left), np.where(ends, edge_r, right)


def _edge(h0, h1, m0, m1):
    """scipy's one-sided three-point PCHIP end slope, limited to stay monotone."""
    slope = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    slope = np.where(np.sign(slope) != np.sign(m0), 0.0, slope)
    limit = (np.sign(m0) != np.sign(m1)) & (np.abs(slope) > 3 * np.abs(m0))
    return np.where(limit, 3 * m0, slope)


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
        info={**_scaled_rebounds(result, scale), "range": (lo, hi)},
    )


def restitution(result: StrokeResult) -> float:
    """The coefficient of restitution c of the stroke's drumhead, from its model's row."""
    model = model_of(result.spec)
    if model.restitution is None:
        raise ParameterError(f"a {model.name} stroke never strikes: it has no restitution")
    return model.restitution(result.spec)


def rebound_speeds(result: StrokeResult) -> np.ndarray:
    """(k,) rad/s the stick leaves the head with after each impact.

    The engine records them in ``info["rebound_speeds"]`` (0 where the stick
    came to rest on the head); otherwise they follow from Eq. 17 as c · ω_before.
    """
    recorded = result.info.get("rebound_speeds")
    if recorded is not None and len(recorded) == len(result.impact_speeds):
        return np.asarray(recorded, dtype=float)
    if not len(result.impact_speeds):
        return result.impact_speeds.copy()
    return result.impact_speeds * restitution(result)


def _scaled_rebounds(result: StrokeResult, scale: float) -> dict:
    """``info`` with its recorded rebound speeds multiplied by ``scale``."""
    if "rebound_speeds" not in result.info:
        return dict(result.info)
    return {**result.info, "rebound_speeds": rebound_speeds(result) * scale}


def reverse(result: StrokeResult) -> StrokeResult:
    """Retrograde: play the stroke backwards in time.

    Sample i becomes sample n−1−i, so an impact at t moves to ``T − t`` with
    ``T = (n − 1) / rate``, the time of the last sample.  In the reversed
    motion the stick *arrives* at the head with the speed it *left* with in
    the original: each reversed impact speed is the original rebound speed
    (``rebound_speeds``, c · ω_before by Eq. 17), and the original impact
    speeds become the rebounds.  An impact that ended in resting contact
    (rebound 0) becomes a silent lift-off and is dropped from the impacts.
    A decaying bounce thus becomes a crescendo of ever louder, wider hits.

    Parameters
    ----------
    result : StrokeResult with angles (n,) and k impacts.
    """
    end = (len(result.angles) - 1) / result.rate
    arrive = rebound_speeds(result)[::-1]
    sounding = arrive > 0
    info = {**result.info, "reversed": not result.info.get("reversed", False)}
    info["rebound_speeds"] = result.impact_speeds[::-1][sounding].copy()
    return replace(
        result,
        angles=result.angles[::-1].copy(),
        grip=result.grip[::-1].copy(),
        impact_times=(end - result.impact_times)[::-1][sounding].copy(),
        impact_speeds=arrive[sounding].copy(),
        info=info,
    )
