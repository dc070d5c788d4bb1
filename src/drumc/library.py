"""The default stroke library of the RDP (thesis 5.2.1) and cached simulation.

``RDP_STROKES`` maps each stroke name to its spec: the single hit, the
preparation sigmoid, and the only-gravity, low-to-high and high-to-low
families at five dynamic levels each, plus the constant-grip (Fig. 25) and
pulse (Fig. 28) strokes.  A dynamic level is the stick's starting angle,
dropped from rest; see docs/physics.md for the resulting impact speeds.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

from .cache import load, store
from .errors import ParameterError
from .physics import engine
from .physics.profiles import Constant, Curve, Pulse
from .physics.spec import BounceStroke, Restore, SigmoidStroke, StrokeResult, StrokeSpec
from .physics.stick import MINIBALL, SNARE

DYNAMICS = ("pp", "p", "mp", "mf", "f")
# Starting angle θ0 (rad, ω0 = 0) per dynamic level: higher start, faster first impact.
LEVEL_THETA0 = {"pp": -0.20, "p": -0.10, "mp": 0.05, "mf": 0.25, "f": 0.50}

# Fig. 26: a low grip, a sudden rise to a firm squeeze, then back to a light one (m/s²).
LOW_TO_HIGH = Curve(((0.0, 10.0), (0.4, 10.0), (0.5, 150.0), (0.9, 150.0), (1.0, 20.0)))
# Fig. 27: a firm squeeze released to nothing.
HIGH_TO_LOW = Curve(((0.0, 150.0), (0.5, 150.0), (0.55, 0.0)))

_SINGLE = BounceStroke(
    theta0=0.0, length_samples=454, restore=Restore(target=0.0, duration=0.3, after_impacts=1)
)


def _families() -> dict[str, StrokeSpec]:
    strokes: dict[str, StrokeSpec] = {}
    for family, grip in (("gravity", Constant(0.0)), ("l2h", LOW_TO_HIGH), ("h2l", HIGH_TO_LOW)):
        for level in DYNAMICS:
            strokes[f"{family}_{level}"] = BounceStroke(theta0=LEVEL_THETA0[level], grip=grip)
    return strokes


RDP_STROKES: dict[str, StrokeSpec] = {
    "single": _SINGLE,
    "prep": SigmoidStroke(start=SNARE.theta_max(MINIBALL), end=0.0, length_samples=5000),
    **_families(),
    "constant": BounceStroke(theta0=0.0, grip=Constant(100.0)),
    "pulse": BounceStroke(theta0=0.0, grip=Pulse(period=0.4, duty=0.05, amplitude=189.0)),
}


def stroke(name: str) -> StrokeSpec:
    """The library stroke called ``name``; an unknown name suggests the closest ones."""
    try:
        return RDP_STROKES[name]
    except KeyError:
        close = difflib.get_close_matches(name, RDP_STROKES, n=3)
        hint = f"did you mean {', '.join(close)}?" if close else f"known: {', '.join(RDP_STROKES)}"
        raise ParameterError(f"unknown stroke {name!r}", hint=hint) from None


def simulate(spec: StrokeSpec) -> StrokeResult:
    """``drumc.physics.engine.simulate`` through the disk cache."""
    cached = load(spec)
    if cached is not None:
        return cached
    result = engine.simulate(spec)
    store(result)
    return result


def simulate_many(specs: Iterable[StrokeSpec]) -> list[StrokeResult]:
    """Simulate several specs (each distinct spec once), in input order."""
    done: dict[StrokeSpec, StrokeResult] = {}
    out = []
    for spec in specs:
        if spec not in done:
            done[spec] = simulate(spec)
        out.append(done[spec])
    return out
