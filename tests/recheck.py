"""An independent re-check of a built stream, from its written files alone.

What a robotics engineer would run before trusting ``drumc build``: it reads
``NAME.angles.txt`` and ``NAME.onsets.csv`` with the standard library and
plain loops, shares no code with ``drumc.safety``, and checks the rules
drumc promises (docs/outputs.md, "Safety"):

- no written sample below the head or outside the joint limits;
- every sampled speed and every impact speed within ``max_speed``;
- every second difference whose stencil holds no impact within ``max_accel``;
- at each impact, what the motor must add beyond the head's rebound
  (|v_after + c·v_before| · rate, one-sided secants through the impact point)
  within ``max_accel``;
- every onset where the stream meets the head: the sample before it lies no
  farther above the head than the stick can travel in the time left (at 1.5×
  the impact speed and the stream's peak acceleration, plus 0.1 mrad).
"""

from __future__ import annotations

import bisect
import csv
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

GAP = 0.25  # ticks: the secants at an impact reach at least this far
TOL = 1e-9  # relative slack on the bounds
MEET = 1e-4  # rad: how close the stream must come to the head at an onset


@dataclass(frozen=True)
class Limits:
    rate: int
    head: float
    min_angle: float
    max_angle: float
    max_speed: float
    max_accel: float
    restitution: float


def limits_from_manifest(folder: Path, name: str) -> Limits:
    """The limits a build states in ``NAME.manifest.json`` (what a host would read)."""
    data = json.loads((folder / f"{name}.manifest.json").read_text())
    lim, head = data["limits"], data["head"]
    return Limits(
        data["rate"],
        head["angle"],
        lim["min_angle"],
        lim["max_angle"],
        lim["max_speed"],
        lim["max_accel"],
        head["restitution"] if head["restitution"] is not None else 1.0,
    )


def read(folder: Path, name: str) -> tuple[list[float], list[tuple[float, float]]]:
    angles = [float(line) for line in (folder / f"{name}.angles.txt").read_text().splitlines()]
    with open(folder / f"{name}.onsets.csv", newline="") as handle:
        onsets = [(float(r["time_s"]), float(r["speed_rad_s"])) for r in csv.DictReader(handle)]
    return angles, onsets


def problems(
    angles: list[float],
    onsets: list[tuple[float, float]],
    lim: Limits,
    heads: list[tuple[float, float]] | None = None,
) -> list[str]:
    """Every broken rule, as text (empty: the stream is safe).

    ``heads``: for one arm of a kit, (head angle, restitution) of each onset's drum;
    ``lim.head`` is then the arm's lowest head, the floor of every sample."""
    out: list[str] = []
    dt, n = 1.0 / lim.rate, len(angles)
    low = max(lim.head, lim.min_angle)
    for i, a in enumerate(angles):
        if a < low or a > lim.max_angle:
            out.append(f"sample {i} at {a!r} rad is outside [{low}, {lim.max_angle}]")
    for i in range(n - 1):
        if abs(angles[i + 1] - angles[i]) * lim.rate > lim.max_speed * (1 + TOL):
            out.append(f"speed {abs(angles[i + 1] - angles[i]) * lim.rate} after sample {i}")
    for t, v in onsets:
        if v > lim.max_speed * (1 + TOL):
            out.append(f"impact at {t} s at {v} rad/s")
    times = [t for t, _ in onsets]
    peak = 0.0
    for j in range(1, n - 1):
        if any((j - 1) * dt < t < (j + 1) * dt for t in _near(times, j * dt, dt)):
            continue
        a = abs(angles[j + 1] - 2 * angles[j] + angles[j - 1]) * lim.rate**2
        peak = max(peak, a)
        if a > lim.max_accel * (1 + TOL):
            out.append(f"accel {a} at sample {j}")
    every = lim
    for k, (t, v) in enumerate(onsets):
        if heads is not None:
            lim = replace(every, head=heads[k][0], restitution=heads[k][1])
        before = _one_sided(angles, times, k, lim, -1)
        after = _one_sided(angles, times, k, lim, +1)
        share = abs(after + lim.restitution * before) * lim.rate
        if share > lim.max_accel * (1 + TOL):
            out.append(f"impact at {t} s asks the motor for {share} rad/s²")
        out += _meets_head(angles, t, v, lim, peak)
    return out


def arm_problems(folder: Path, name: str) -> dict[str, list[str]]:
    """Each arm of a kit build re-checked from its own angles file, the kit's onsets
    (its rows) and the manifest's per-arm limits and per-drum heads."""
    data = json.loads((folder / f"{name}.manifest.json").read_text())
    with open(folder / f"{name}.onsets.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    out = {}
    for arm, entry in data["arms"].items():
        lim = entry["limits"]
        limits = Limits(
            entry["rate"],
            entry["head"]["angle"],
            lim["min_angle"],
            lim["max_angle"],
            lim["max_speed"],
            lim["max_accel"],
            1.0,
        )
        file = next(f for f in entry["files"] if f.endswith(".angles.txt"))
        angles = [float(line) for line in (folder / file).read_text().splitlines()]
        mine = [r for r in rows if r["arm"] == arm]
        onsets = [(float(r["time_s"]), float(r["speed_rad_s"])) for r in mine]
        heads = [(entry["heads"][r["drum"]], data["drums"][r["drum"]]["restitution"]) for r in mine]
        out[arm] = problems(angles, onsets, limits, heads)
    return out


def _near(times: list[float], t: float, dt: float) -> list[float]:
    lo = bisect.bisect_left(times, t - dt)
    hi = bisect.bisect_right(times, t + dt)
    return times[lo:hi]


def _one_sided(angles, times, k, lim: Limits, side: int) -> float:
    """Secant velocity from impact k to the nearest knot ≥ GAP ticks away on ``side``."""
    t = times[k]
    if side < 0:
        j = math.floor((t - GAP / lim.rate) * lim.rate)
        neighbour = times[k - 1] if k > 0 else None
        nearer = neighbour is not None and t - neighbour < t - j / lim.rate
        inside = j >= 0
    else:
        j = math.ceil((t + GAP / lim.rate) * lim.rate)
        neighbour = times[k + 1] if k + 1 < len(times) else None
        nearer = neighbour is not None and neighbour - t < j / lim.rate - t
        inside = j < len(angles)
    if nearer:
        return 0.0  # head to head
    if not inside:
        return 0.0  # the arm rests before the stream starts and after it ends
    return (angles[j] - lim.head) / (j / lim.rate - t)


def _meets_head(angles, t: float, v: float, lim: Limits, peak: float) -> list[str]:
    k = math.floor(t * lim.rate)
    if not 0 <= k < len(angles):
        return [f"onset at {t} s lies outside the stream"]
    left = t - k / lim.rate
    # Travel at the impact speed plus the stream's own acceleration, and 0.1 mrad
    # (a fifteenth of an RDP encoder count) for stretched strokes, whose flights
    # are interpolated between the impact knots.
    reach = 1.5 * v * left + peak * left * left + MEET

    if angles[k] - lim.head > reach:
        return [
            f"onset at {t} s: the stream is {angles[k] - lim.head:.4f} rad above the head "
            f"{left * 1000:.3f} ms before it, farther than {reach:.4f} rad at {v} rad/s"
        ]
    return []
