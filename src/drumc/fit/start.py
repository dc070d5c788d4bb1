"""Where the fit starts: which onset is which bounce, read off a linearised bounce.

Under a constant downward acceleration the flights of a free bounce form a
geometric series of ratio c: interval k (from 0) is D·c^k, D the first one.
The drumhead's tilt makes a high flight a little longer than that, by a share
that grows with its height, i.e. with c^2k: the series used here is
D·c^k·(1 + e·c^2k), impact times its running sum from t1.  It costs
microseconds to evaluate, so every plausible choice of the first two impacts
among the first CANDIDATES onsets (an early extra knock, a missed early
bounce) is fitted robustly with nearest pairing, and the best one tells the
engine-based fit which onsets are which bounces, and where to start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .model import pair

CANDIDATES = 4  # the first two impacts are sought among the first this many onsets
SERIES = 400  # impacts in the series: far more than any recording shows
F_SCALE = 1e-3  # s: what the series still misses of the exact flights
WINDOWS = (6, 12, 24, 10**6)  # onsets fitted in each round
X_SCALE = np.array([1e-3, 1e-3, 0.01, 0.01])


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


def series(
    first: float, interval: float, c: float, e: float = 0.0, count: int = SERIES
) -> np.ndarray:
    """(count,) impact times of the (nearly) geometric bounce."""
    k = np.arange(count - 1)
    flights = interval * c**k * (1 + e * c ** (2 * k))
    return first + np.concatenate([[0.0], np.cumsum(flights)])


def geometric_start(times: np.ndarray) -> Start:
    """The best nearly geometric series over every choice of the first two impacts."""
    n = len(times)
    best: Start | None = None
    for a in range(min(CANDIDATES, n - 2)):
        for b in range(a + 1, min(a + CANDIDATES, n - 1)):
            # Onsets between the two chosen impacts are taken for extras here.
            kept = np.concatenate([times[a : a + 1], times[b:]])
            d = np.diff(kept[:6])
            c0 = float(np.clip(np.median(d[1:] / d[:-1]), 0.05, 0.99))
            start = _fit(times, a, np.array([times[a], times[b] - times[a], c0, 0.0]))
            if best is None or start.cost < best.cost:
                best = start
    assert best is not None  # the caller has at least three onsets: one pair is tried
    return best


def _cost(residuals: np.ndarray, unpaired: int) -> float:
    z = (residuals / F_SCALE) ** 2
    return float(np.sum(2 * (np.sqrt(1 + z) - 1)) + unpaired * 2 * (np.sqrt(1 + 100) - 1))


def _fit(times: np.ndarray, first: int, x: np.ndarray) -> Start:
    """Fit the series from onset ``first`` on, over a window of onsets that grows, so the
    early, reliable bounces set c before the later ones are paired by it."""
    bounds = ([times[0] - 1.0, 1e-4, 0.05, -0.2], [times[-1], 10.0, 0.995, 0.2])
    x = np.clip(x, *bounds)
    for window in WINDOWS:
        part = times[first : first + window]
        rows, cols = pair(part, series(*x))
        if len(rows) >= 3:

            def fun(p, rows=rows, cols=cols, part=part):
                return series(*p)[cols] - part[rows]

            x = least_squares(
                fun, x, bounds=bounds, loss="soft_l1", f_scale=F_SCALE, x_scale=X_SCALE
            ).x
    rows, cols = pair(times, series(*x))
    residuals = series(*x)[cols] - times[rows]
    return Start(
        float(x[0]), float(x[1]), float(x[2]), rows, cols, _cost(residuals, len(times) - len(rows))
    )
