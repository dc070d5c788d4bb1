"""Front door of the physics: ``simulate(spec) -> StrokeResult`` for every registered model.

Uncached; ``drumc.library.simulate`` adds the disk cache.  Bump
``ENGINE_VERSION`` whenever a change alters any simulated sample, so cached
strokes from older engines are rebuilt rather than trusted.
"""

from __future__ import annotations

from ..models import model_of
from .spec import StrokeResult, StrokeSpec

ENGINE_VERSION = "4"


def simulate(spec: StrokeSpec) -> StrokeResult:
    """Validate and simulate one stroke through its model's row in ``drumc.models``."""
    model = model_of(spec)
    model.validate(spec)
    return model.simulate(spec)
