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


def load_solvers() -> None:
    """Import what the models simulate with (scipy, half a second) before forking workers.

    The models import it on first use, so a compile from the cache never pays
    for it; workers forked after this call share it instead of each importing it.
    """
    import scipy.integrate  # noqa: F401
    import scipy.optimize  # noqa: F401
