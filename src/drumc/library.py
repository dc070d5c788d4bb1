"""The default stroke library of the RDP (thesis 5.2.1) and cached simulation.

The library itself is written in the orchestra language, in the shipped
``orchestra/rdp.orc``: the single hit, the preparation sigmoid, the
only-gravity, low-to-high and high-to-low families at five dynamic levels
each, plus the constant-grip (Fig. 25) and pulse (Fig. 28) strokes.  A
dynamic level is the stick's starting angle, dropped from rest; see
docs/physics.md for the resulting impact speeds.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping
from types import MappingProxyType

from .cache import load, store
from .errors import ParameterError, did_you_mean
from .lang.resolve import load_orchestra
from .physics import engine
from .physics.spec import StrokeResult, StrokeSpec
from .resources import data_dir


@functools.lru_cache(maxsize=1)
def rdp_strokes() -> Mapping[str, StrokeSpec]:
    """The strokes of the default orchestra ``rdp``, by name, in file order (read once)."""
    return MappingProxyType(load_orchestra(data_dir("orchestra") / "rdp.orc").strokes)


def stroke(name: str) -> StrokeSpec:
    """The library stroke called ``name``; an unknown name suggests the closest ones."""
    strokes = rdp_strokes()
    try:
        return strokes[name]
    except KeyError:
        hint = did_you_mean(name, strokes, list_all=True)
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
