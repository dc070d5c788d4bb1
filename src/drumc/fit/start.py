"""Where the fit starts: which onset is which bounce, read off a linearised bounce.

Under a constant downward acceleration the flights of a free bounce form a
geometric series of ratio c, so impact k (from 0) falls at
t1 + D·(1 − c^k)/(1 − c), D the first interval.  The series costs
microseconds to evaluate, so every plausible choice of the first two impacts
among the first CANDIDATES onsets (an early extra knock, a missed early
bounce) is fitted robustly with nearest pairing, and the best one tells the
engine-based fit which onsets are which bounces, and where to start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .model import pair, restitution_from_intervals

CANDIDATES = 4  # the first two impacts are sought among the first this many onsets
SERIES = 400  # impacts in the series: far more than any recording shows
F_SCALE = 2e-3  # s: the linearisation is off by up to ~1 ms on the first, highest bounces
ROUNDS = 3  # pairing rounds per candidate


@dataclass(frozen=True)
class Start:
    """first: recording time of the first impact; interval: the first bounce interval;
    rows, cols: (m,) onset indices and the bounce numbers they are paired with."""

    first: float
    interval: float
    restitution: float
    rows: np.ndarray
    cols: np.ndarray
    cost: float


def series(first: float, interval: float, c: float, count: int = SERIES) -> np.ndarray:
    """(count,) impact times of the geometric bounce."""
    k = np.arange(count)
    return first + interval * (1 - c**k) / (1 - c)


def geometric_start(times: np.ndarray) -> Start:
    """The best geometric series over every choice of first two impacts."""
    n = len(times)
    best = None
    for a in range(min(CANDIDATES, n - 2)):
        for b in range(a + 1, min(a + CANDIDATES, n - 1)):
            # Onsets between the two chosen impacts are taken for extras here.
            c0 = restitution_from_intervals(np.concatenate([times[a : a + 1], times[b:]]))
            start = _fit(times, np.array([times[a], times[b] - times[a], c0]))
            if best is None or start.cost < best.cost:
                best = start
    return best


def _cost(residuals: np.ndarray, unpaired: int) -> float:
    z = (residuals / F_SCALE) ** 2
    return float(np.sum(2 * (np.sqrt(1 + z) - 1)) + unpaired * 2 * (np.sqrt(1 + 100) - 1))


def _fit(times: np.ndarray, x: np.ndarray) -> Start:
    bounds = ([times[0] - 1.0, 1e-4, 0.05], [times[-1], 10.0, 0.995])
    x = np.clip(x, *bounds)
    for _ in range(ROUNDS):
        rows, cols = pair(times, series(*x))
        if len(rows) < 3:
            break

        def fun(p, rows=rows, cols=cols):
            return series(*p)[cols] - times[rows]

        x = least_squares(fun, x, bounds=bounds, loss="soft_l1", f_scale=F_SCALE).x
    rows, cols = pair(times, series(*x))
    residuals = series(*x)[cols] - times[rows]
    return Start(float(x[0]), float(x[1]), float(x[2]), rows, cols,
                 _cost(residuals, len(times) - len(rows)))
