"""Front door of the physics: ``simulate(spec) -> StrokeResult`` for every stroke model.

Uncached; ``drumc.library.simulate`` adds the disk cache.  Bump
``ENGINE_VERSION`` whenever a change alters any simulated sample, so cached
strokes from older engines are rebuilt rather than trusted.
"""

from __future__ import annotations

from ..errors import ParameterError
from .bounce import simulate_bounce
from .oscillator import simulate_oscillator
from .restore import simulate_sigmoid
from .spec import BounceStroke, OscillatorStroke, SigmoidStroke, StrokeResult, StrokeSpec
from .validate import check_common

ENGINE_VERSION = "4"

_MODELS = {
    BounceStroke: simulate_bounce,
    OscillatorStroke: simulate_oscillator,
    SigmoidStroke: simulate_sigmoid,
}


def simulate(spec: StrokeSpec) -> StrokeResult:
    """Simulate one stroke at its ``rate`` for ``length_samples`` samples."""
    model = _MODELS.get(type(spec))
    if model is None:
        raise ParameterError(f"not a stroke specification: {type(spec).__name__}")
    if isinstance(spec, SigmoidStroke):
        check_common(spec)
    return model(spec)
