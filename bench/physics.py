"""Physics benchmark: library simulation time (cold, warm) and impact-time accuracy.

Run as ``.venv/bin/python bench/physics.py``.  Accuracy is measured against the
closed-form solution for constant forcing (``drumc.physics.exact``), for this
engine and for the thesis's approach: a fixed-step 1 kHz RK4 integrator that
notices an impact on the sample grid.
"""

from __future__ import annotations

import math
import os
import statistics
import tempfile
import time

import numpy as np

from drumc import frontend, library
from drumc.physics.engine import simulate
from drumc.physics.exact import exact_impacts
from drumc.physics.profiles import Constant
from drumc.physics.spec import BounceStroke
from drumc.physics.stick import MINIBALL, SNARE, STANDARD_GRAVITY

CASES = [  # (theta0 rad, omega0 rad/s, grip m/s²)
    (0.0, 0.0, 0.0),
    (0.5, 0.0, 0.0),
    (0.25, 2.0, 50.0),
    (-0.1, -3.0, 150.0),
]
N_IMPACTS = 30
REPEATS = 5


# The thesis's 17 (5.2.1); rdp.orc adds the Fig. 25 and Fig. 28 strokes.
THESIS_17 = [name for name in frontend.rdp_strokes() if name not in ("constant", "pulse")]


def time_library(names: list[str]) -> tuple[list[float], list[float]]:
    """Wall times of simulating ``names`` into an empty cache, then from it."""
    specs = [frontend.rdp_strokes()[name] for name in names]
    cold, warm = [], []
    for _ in range(REPEATS):
        with tempfile.TemporaryDirectory() as folder:
            os.environ["DRUMC_CACHE_DIR"] = folder
            start = time.perf_counter()
            library.simulate_many(specs)
            cold.append(time.perf_counter() - start)
            start = time.perf_counter()
            library.simulate_many(specs)
            warm.append(time.perf_counter() - start)
    return cold, warm


def rk4_impacts(
    A: float, theta0: float, omega0: float, floor: float, c: float, count: int, interpolate: bool
) -> np.ndarray:
    """Fixed-step 1 kHz RK4; an impact is noticed at the first sample below the head.

    Plain: the impact is put on that sample and its velocity reflected (what a
    fixed-step Simulink model does without zero-crossing detection).  With
    ``interpolate`` the crossing time and velocity are interpolated linearly
    between the two samples and the rest of the step is integrated from the
    rebound, so the grid is kept.
    """
    h = 1e-3

    def f(y):
        return np.array([y[1], -A * math.cos(y[0])])

    def rk4(y, dt):
        k1 = f(y)
        k2 = f(y + 0.5 * dt * k1)
        k3 = f(y + 0.5 * dt * k2)
        k4 = f(y + dt * k3)
        return y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    y, t, hits = np.array([theta0, omega0]), 0.0, []
    while len(hits) < count and t < 60:
        new = rk4(y, h)
        if new[0] < floor and new[1] < 0:
            if interpolate:
                frac = (y[0] - floor) / (y[0] - new[0])
                speed = y[1] + frac * (new[1] - y[1])
                new = rk4(np.array([floor, -c * speed]), (1 - frac) * h)
            else:
                frac, new = 1.0, np.array([floor, -c * new[1]])
            hits.append(t + frac * h)
        y, t = new, t + h
    return np.array(hits)


def accuracy(count: int) -> list[tuple[str, float, float, float]]:
    """Max |impact time − exact| over the first ``count`` impacts: engine, RK4, RK4 + interp."""
    alpha, beta = MINIBALL.gains
    floor = SNARE.theta_max(MINIBALL)
    c = SNARE.restitution
    rows = []
    for theta0, omega0, grip in CASES:
        A = alpha * STANDARD_GRAVITY + beta * grip
        exact, _ = exact_impacts(A, theta0, omega0, floor, c, N_IMPACTS)
        spec = BounceStroke(
            theta0=theta0,
            omega0=omega0,
            grip=Constant(grip),
            restore=None,
            rest_threshold=1e-4,
            length_samples=int(exact[-1] * 1000) + 100,
        )
        exact = exact[:count]
        engine = simulate(spec).impact_times[:count]
        grid = rk4_impacts(A, theta0, omega0, floor, c, count, interpolate=False)
        interp = rk4_impacts(A, theta0, omega0, floor, c, count, interpolate=True)
        label = f"θ0={theta0:+.2f} ω0={omega0:+.1f} a={grip:5.1f}"
        rows.append((label, *(float(np.max(np.abs(x - exact))) for x in (engine, grid, interp))))
    return rows


def report_times(label: str, names: list[str]) -> None:
    cold, warm = time_library(names)
    print(f"{label}: {len(names)} strokes, {REPEATS} runs (median / min), {os.cpu_count()} cores")
    print(
        f"  cold (simulate + write cache): {statistics.median(cold):.3f} / {min(cold):.3f} s"
        f"   target <= 0.5 s"
    )
    print(
        f"  warm (read cache):             {statistics.median(warm):.4f} / {min(warm):.4f} s"
        f"  target <= 0.05 s"
    )


def report_accuracy(count: int) -> None:
    print(f"\nmax impact-time error over the first {count} impacts vs the exact solution")
    print(f"  {'case':34s} {'engine':>10s} {'RK4 1 kHz':>12s} {'RK4 + interp':>13s}")
    for label, engine, grid, interp in accuracy(count):
        print(f"  {label:34s} {engine * 1e6:8.4f} µs {grid * 1e6:9.1f} µs {interp * 1e6:10.1f} µs")


def main() -> None:
    print(f"load average before: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    report_times("thesis library", THESIS_17)
    report_times("rdp.orc", list(frontend.rdp_strokes()))
    report_accuracy(10)
    report_accuracy(N_IMPACTS)
    print("  target for the engine <= 1 µs")


if __name__ == "__main__":
    main()
