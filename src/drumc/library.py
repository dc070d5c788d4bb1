"""Cached simulation: a stroke spec → its simulated result, through the disk cache.

The back end of the stroke library; the library's strokes themselves are an
orchestra file, read by the front end (``drumc.frontend.rdp_strokes``).
"""

from __future__ import annotations

from collections.abc import Iterable

from .cache import load, store
from .physics import engine
from .physics.spec import StrokeResult, StrokeSpec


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
