"""The bounce model as the fit sees it: parameters, simulated impact times, pairing.

Physical parameters: the restitution c, the grip a_ext (a constant, or a
linear curve through ``grip_knots`` values equally spaced over the stroke),
the starting angle θ0, the starting speed ω0 (fixed at 0 unless asked for),
and the latency: the recording time of the stroke's start, after
``trigger``.  Every model evaluation is the engine's exact, event-located
simulation (``drumc.physics.engine.simulate``, no restore), memoised by
parameters.

The solver works in other coordinates, chosen so that the well-determined
directions are separate from the poorly determined one (docs/fit.md): instead
of θ0 the drop time τ (how long the fall from θ0 takes, linearised:
v1 / A'), and instead of the latency λ, the recording time of the first
impact (latency + trigger + τ).  Onset times pin τ and λ down directly; what
is left to the grip is only the small nonlinear part of the motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..physics.engine import simulate
from ..physics.profiles import Constant, Curve
from ..physics.spec import BounceStroke
from ..physics.stick import MINIBALL, SNARE, STANDARD_GRAVITY, Drum, Stick

RATE = 1000  # Hz of the simulations: impact times are event-located, independent of it
GATE = 0.4  # a pair is at most this fraction of the model's shorter neighbouring interval apart
GRIP_BOUNDS = (-60.0, 2000.0)  # m/s²: a lift of more than 60 would nearly cancel gravity
MAX_THETA0 = 1.4  # rad: a start near vertical is not a drumming stroke
# Typical size of each solver coordinate (its x_scale).
SCALES = {"restitution": 0.01, "grip": 10.0, "drop": 0.005, "omega0": 0.2, "first": 1e-3}
# Finite-difference steps, relative to max(1, |x|) as scipy takes them.  The engine's
# impact times carry ~1e-10 s of round-off, and a grip change moves them only by
# ~4e-6 s per m/s² (docs/fit.md), so the grip needs a far larger step than the rest.
STEPS = {"restitution": 1e-6, "grip": 1e-2, "drop": 1e-6, "omega0": 1e-5, "first": 1e-6}


@dataclass(frozen=True)
class FitSetup:
    """What is known about the recording; ``None`` for theta0/omega0 means "fit it"."""

    stick: Stick = MINIBALL
    drum_height: float = SNARE.height
    gravity: float = STANDARD_GRAVITY
    grip_knots: int = 1
    theta0: float | None = None
    omega0: float | None = 0.0
    trigger: float = 0.0  # s: recording time at which the stroke was commanded
    # rad/s: low, so the model makes every audible bounce (much lower and the engine
    # spends its time on bounces of nanoradians)
    rest_threshold: float = 0.01

    @property
    def floor(self) -> float:
        return Drum(self.drum_height).theta_max(self.stick)


class Layout:
    """The solver's coordinates and the physical values they stand for."""

    def __init__(self, setup: FitSetup):
        self.setup = setup
        self.names = ["restitution"] + [f"grip{i}" for i in range(setup.grip_knots)]
        self.names += ["drop"] if setup.theta0 is None else []
        self.names += ["omega0"] if setup.omega0 is None else []
        self.names.append("first")
        self.physical_names = [n if n != "drop" else "theta0" for n in self.names]
        self.physical_names[-1] = "latency_s"

    def values(self, x: np.ndarray) -> dict:
        """Physical values: restitution, grip (tuple), theta0, omega0, latency_s."""
        named = dict(zip(self.names, (float(v) for v in x), strict=True))
        s = self.setup
        grip = tuple(named[f"grip{i}"] for i in range(s.grip_knots))
        accel = self._accel(grip[0])
        cos_floor = math.cos(s.floor)
        if s.theta0 is None:
            drop = named["drop"]
            rise = 0.5 * drop * drop * accel * cos_floor * cos_floor
            theta0 = math.asin(min(math.sin(s.floor) + rise, math.sin(MAX_THETA0)))
        else:
            theta0 = s.theta0
            rise = math.sin(theta0) - math.sin(s.floor)
            drop = math.sqrt(2 * rise / accel) / cos_floor
        return {
            "restitution": named["restitution"],
            "grip": grip,
            "theta0": theta0,
            "omega0": named.get("omega0", s.omega0),
            "latency_s": named["first"] - s.trigger - drop,
        }

    def physical(self, x: np.ndarray) -> np.ndarray:
        """The fitted physical values as a vector, in ``physical_names`` order."""
        v = self.values(x)
        out = [v["restitution"], *v["grip"]]
        out += [v["theta0"]] if self.setup.theta0 is None else []
        out += [v["omega0"]] if self.setup.omega0 is None else []
        return np.array([*out, v["latency_s"]])

    def vector(self, values: dict, first_impact: float) -> np.ndarray:
        """Solver coordinates for physical ``values`` whose first impact is at ``first_impact``."""
        s = self.setup
        accel = self._accel(values["grip"][0])
        rise = math.sin(values["theta0"]) - math.sin(s.floor)
        named = {
            "restitution": values["restitution"],
            "drop": math.sqrt(2 * max(rise, 1e-12) / accel) / math.cos(s.floor),
            "omega0": values["omega0"],
            "first": first_impact,
        }
        named |= {f"grip{i}": g for i, g in enumerate(values["grip"])}
        return np.array([named[n] for n in self.names], dtype=float)

    def bounds(self, times: np.ndarray) -> tuple[list[float], list[float]]:
        """Bounds of each coordinate; the first impact lies within the onsets' span
        (or up to 1 s before it, if the detector missed it)."""
        table = {
            "restitution": (0.05, 0.999),
            "drop": (1e-4, 2.0),
            "omega0": (-30.0, 30.0),
            "first": (times[0] - 1.0, times[-1]),
        }
        pairs = [table.get(n, GRIP_BOUNDS) for n in self.names]
        return [p[0] for p in pairs], [p[1] for p in pairs]

    def scales(self) -> np.ndarray:
        return np.array([SCALES["grip" if n.startswith("grip") else n] for n in self.names])

    def steps(self) -> np.ndarray:
        return np.array([STEPS["grip" if n.startswith("grip") else n] for n in self.names])

    def _accel(self, grip: float) -> float:
        alpha, beta = self.setup.stick.gains
        return max(alpha * self.setup.gravity + beta * grip, 1e-6)


def stroke_spec(setup: FitSetup, values: dict, grip_times, length: int) -> BounceStroke:
    """The bounce stroke of physical ``values`` (free: no restore), ``length`` samples."""
    grip = values["grip"]
    profile = (
        Constant(grip[0]) if len(grip) == 1 else Curve(tuple(zip(grip_times, grip, strict=True)))
    )
    return BounceStroke(
        stick=setup.stick,
        drum=Drum(setup.drum_height, values["restitution"]),
        theta0=values["theta0"],
        omega0=values["omega0"],
        grip=profile,
        gravity=Constant(setup.gravity),
        length_samples=length,
        restore=None,
        rest_threshold=setup.rest_threshold,
        rate=RATE,
    )


class Model:
    """Memoised model impact times, in the recording's clock, for solver vectors."""

    def __init__(self, layout: Layout, grip_times: tuple, length: int):
        self.layout, self.grip_times, self.length = layout, grip_times, length
        self.memo: dict[tuple, np.ndarray] = {}
        self.evaluations = 0

    def times(self, x: np.ndarray) -> np.ndarray:
        key = tuple(float(v) for v in x)
        if key not in self.memo:
            values = self.layout.values(x)
            spec = stroke_spec(self.layout.setup, values, self.grip_times, self.length)
            try:
                hits = simulate(spec).impact_times
            except ParameterError:
                hits = np.empty(0)
            self.evaluations += 1
            self.memo[key] = hits + values["latency_s"] + self.layout.setup.trigger
        return self.memo[key]


def pair(measured: np.ndarray, model: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest one-to-one pairs (onset indices, impact indices), each within the gate.

    An assignment problem on |measured − model|, with pairs beyond the gate
    (GATE of the model's shorter neighbouring interval) forbidden and one
    "unpaired" choice per onset that costs more than any allowed pair: an extra
    onset stays unpaired instead of pushing its neighbours off their impacts.
    """
    if not model.size or not measured.size:
        return np.empty(0, dtype=int), np.empty(0, dtype=int)
    gaps = np.diff(model)
    widest = gaps.max() if gaps.size else 1.0
    left = np.concatenate([[widest], gaps])
    right = np.concatenate([gaps, [gaps[-1] if gaps.size else widest]])
    gate = GATE * np.minimum(left, right)
    # Only impacts that could be within some onset's gate take part (speed).
    near = np.flatnonzero((model + gate >= measured[0]) & (model - gate <= measured[-1]))
    if not near.size:
        return np.empty(0, dtype=int), np.empty(0, dtype=int)
    cost = np.abs(measured[:, None] - model[None, near])
    forbidden = cost > gate[None, near]
    unpaired = float(gate[near].max()) * 1.001 + 1e-12
    cost[forbidden] = 1e6
    full = np.hstack([cost, np.full((len(measured), len(measured)), unpaired)])
    from scipy.optimize import linear_sum_assignment  # here: designs import this module

    rows, cols = linear_sum_assignment(full)
    ok = cols < len(near)
    ok[ok] &= ~forbidden[rows[ok], cols[ok]]
    return rows[ok], near[cols[ok]]


def initial_values(c: float, first: float, setup: FitSetup, grip: float) -> dict:
    """Start values from restitution ``c`` and first bounce interval ``first`` (s),
    read as a linearised free bounce.

    With a constant downward acceleration A' = A·cos θ_max (A = αg + β·grip)
    the first interval 2c·v1/A' fixes the first impact speed v1, and the drop
    from rest, of height v1²/2A, fixes θ0.  With θ0 known, the same relations
    give the grip.
    """
    alpha, beta = setup.stick.gains
    floor = setup.floor
    if setup.theta0 is not None:
        rise = math.sin(setup.theta0) - math.sin(floor)
        total = 2 * rise * (2 * c / first) ** 2 / math.cos(floor) ** 2
        grip = (total - alpha * setup.gravity) / beta
    grip = float(np.clip(grip, *GRIP_BOUNDS))
    accel = max(alpha * setup.gravity + beta * grip, 1e-6)
    v1 = first * accel * math.cos(floor) / (2 * c)
    theta0 = setup.theta0
    if theta0 is None:
        rise = v1 * v1 / (2 * accel)
        theta0 = math.asin(min(math.sin(floor) + rise, math.sin(MAX_THETA0)))
    return {
        "restitution": c,
        "grip": (grip,) * setup.grip_knots,
        "theta0": max(theta0, floor + 1e-5),
        "omega0": 0.0 if setup.omega0 is None else setup.omega0,
    }


def restitution_from_intervals(times: np.ndarray) -> float:
    """c from a log-linear fit of the bounce intervals (exact for a geometric series).

    Intervals that break the shrinking trend by more than 30 % (a missed or an
    extra onset) are left out.
    """
    d = np.diff(np.asarray(times, dtype=float))
    ratio = d[1:] / d[:-1]
    typical = float(np.median(ratio)) if ratio.size else 0.8
    ok = np.concatenate([[True], np.abs(ratio / typical - 1) < 0.3])
    k = np.flatnonzero(ok & (d > 0))
    if k.size < 2:
        return float(np.clip(typical, 0.1, 0.98))
    slope = np.polyfit(k, np.log(d[k]), 1)[0]
    return float(np.clip(math.exp(slope), 0.1, 0.98))
