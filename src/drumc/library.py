"""Cached simulation: a stroke spec → its simulated result, through the disk cache.

The back end of the stroke library; the library's strokes themselves are an
orchestra file, read by the front end (``drumc.frontend.rdp_strokes``).
"""

from __future__ import annotations

import functools
from collections.abc import Iterable

from . import forks
from .cache import load, store
from .errors import DrumcError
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


def simulate_missing(specs: Iterable[StrokeSpec]) -> dict[StrokeSpec, StrokeResult]:
    """Each distinct spec's result: from the cache, and those it lacks simulated in parallel.

    An empty cache is the cold start of a build, a few dozen independent
    simulations: they run on every core (``drumc.forks``) and are stored.  A
    spec whose simulation fails is left out, for the caller to simulate again
    where its error can name the note.
    """
    found = {spec: load(spec) for spec in dict.fromkeys(specs)}
    missing = [spec for spec, result in found.items() if result is None]
    batches = _batches(missing, forks.cores())
    jobs = [functools.partial(_simulate_batch, batch) for batch in batches]
    # scipy imported once (by the standby drumc.cli started, or here), not in every child.
    for batch, results in zip(batches, forks.run(jobs, prepare=engine.load_solvers), strict=True):
        found.update(zip(batch, results, strict=True))
    return {spec: result for spec, result in found.items() if result is not None}


def _batches(specs: list[StrokeSpec], n: int) -> list[list[StrokeSpec]]:
    """``specs`` in at most ``n`` batches of about equal length in samples (longest first)."""
    batches: list[list[StrokeSpec]] = [[] for _ in range(min(n, len(specs)))]
    loads = [0] * len(batches)
    for spec in sorted(specs, key=lambda s: -s.length_samples):
        lightest = loads.index(min(loads))
        batches[lightest].append(spec)
        loads[lightest] += spec.length_samples
    return batches


def _simulate_batch(specs: list[StrokeSpec]) -> list[StrokeResult | None]:
    return [_simulated_or_none(spec) for spec in specs]


def _simulated_or_none(spec: StrokeSpec) -> StrokeResult | None:
    try:
        result = engine.simulate(spec)
    except DrumcError:
        return None
    store(result)
    return result
