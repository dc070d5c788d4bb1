"""The stroke-model registry: a new model is one module and one row, nothing else.

The toy model below is defined and registered here alone; the orchestra, the
engine, the transforms and ``drumc stroke`` pick it up from its row.
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pytest

from drumc import transforms
from drumc.cli import main
from drumc.compiler import compile_file_full
from drumc.errors import ParameterError
from drumc.lang import fields as f
from drumc.models import COMMON_FIELDS, COMMON_FLAGS, MODELS, Flag, Model, model_of, register
from drumc.physics.spec import StrokeResult
from drumc.physics.stick import MINIBALL, SNARE
from drumc.physics.validate import check_common

HEAD = SNARE.theta_max(MINIBALL)
REST_SPEED = 0.05  # rad/s: slower rebounds end on the head


@dataclass(frozen=True, slots=True)
class ToyStroke:
    """A stick dropped from ``drop`` rad under a constant ``accel``, bouncing on the head."""

    drop: float = 0.3
    accel: float = 30.0  # rad/s²
    restitution: float = 0.5
    length_samples: int = 1000
    rate: int = 1000


@dataclass(frozen=True, slots=True)
class SilentToy(ToyStroke):
    """The same stroke, registered as a model that claims it never strikes."""


def simulate_toy(spec: ToyStroke) -> StrokeResult:
    """Parabolic flights between exactly known impacts; no rebound speeds recorded."""
    t = np.arange(spec.length_samples) / spec.rate
    height = np.zeros(len(t))
    a, t0, y0, up = spec.accel, 0.0, spec.drop - HEAD, 0.0
    impacts, speeds = [], []
    while True:
        t_hit = t0 + (up + math.sqrt(up * up + 2 * a * y0)) / a
        flight = (t >= t0) & (t < t_hit)
        height[flight] = y0 + up * (t[flight] - t0) - a / 2 * (t[flight] - t0) ** 2
        if t_hit >= t[-1]:
            break
        impacts.append(t_hit)
        speeds.append(a * (t_hit - t0) - up)
        t0, y0, up = t_hit, 0.0, spec.restitution * speeds[-1]
        if up < REST_SPEED:
            break
    angles = HEAD + np.maximum(height, 0.0)
    grip = np.zeros(len(t))
    return StrokeResult(angles, np.array(impacts), np.array(speeds), grip, spec, HEAD, spec.rate)


def validate_toy(spec: ToyStroke) -> None:
    check_common(spec)
    if not spec.drop > HEAD:
        raise ParameterError(f"drop must be above the head ({HEAD:.4f} rad), got {spec.drop:g}")


def toy_row(name="toy", spec=ToyStroke, restitution=lambda spec: spec.restitution):
    return Model(
        name=name,
        spec=spec,
        simulate=simulate_toy,
        validate=validate_toy,
        restitution=restitution,
        head=(lambda spec: HEAD) if restitution is not None else None,
        fields={
            "drop": ("drop", f.scalar("angle")),
            "accel": ("accel", f.scalar("angular_accel")),
            "restitution": ("restitution", f.scalar("fraction")),
            **COMMON_FIELDS,
        },
        flags=(*COMMON_FLAGS, Flag("drop", "drop", "starting angle", "RAD")),
    )


@pytest.fixture
def toy():
    row = register(toy_row())
    yield row
    del MODELS["toy"]


SCORE = """orchestra "toys"
i 0.5s toyhit
i 2s   toyhit reverse
i 3.5s toyhit stretch=1.5
i 5.5s toyhit reverse stretch=0.8
"""


def test_a_registered_model_plays_in_a_score_reversed_and_stretched(toy, tmp_path):
    (tmp_path / "toys.orc").write_text(
        "stroke toyhit model=toy drop=0.35rad accel=30rad/s² restitution=50% length=1s\n"
        # A reversed toy leaves the head 1/c = 2× faster than it lands: the motor's
        # share at the impact needs more than the RDP's 5000 rad/s².
        "controller toyarm max_accel=50000rad/s²\n"
    )
    (tmp_path / "piece.drum").write_text(SCORE)
    stream = compile_file_full(tmp_path / "piece.drum").stream
    spec = ToyStroke(drop=0.35, restitution=0.5)
    plain = simulate_toy(spec)
    times, speeds = plain.impact_times, plain.impact_speeds
    end = (spec.length_samples - 1) / spec.rate
    expected = {  # note → (onset times, onset speeds)
        0: (0.5 + times, speeds),
        1: (2.0 + (end - times)[::-1], 0.5 * speeds[::-1]),  # the row's c, not 1
        2: (3.5 + 1.5 * times, speeds / 1.5),
        3: (5.5 + (0.799 - 0.8 * times)[::-1], 0.5 * speeds[::-1] / 0.8),  # 800 samples
    }
    assert len(times) > 3
    for note, (want_t, want_v) in expected.items():
        onsets = [o for o in stream.onsets if o.note == note]
        assert all(o.stroke == "toyhit" for o in onsets)
        np.testing.assert_allclose([o.time for o in onsets], want_t, atol=1e-9)
        np.testing.assert_allclose([o.speed for o in onsets], want_v, rtol=1e-12)


def test_drumc_stroke_reads_a_registered_models_flags(toy, tmp_path):
    assert model_of(ToyStroke()) is toy
    args = ["--model", "toy", "--drop", "0.2", "--no-audio", "--no-plot", "-o", str(tmp_path)]
    assert main(["stroke", *args]) == 0
    angles = np.loadtxt(tmp_path / "stroke.txt")
    np.testing.assert_allclose(angles, simulate_toy(ToyStroke(drop=0.2)).angles, atol=1e-15)
    assert main(["stroke", "--model", "toy", "--theta0", "1", "-o", str(tmp_path / "x")]) == 2


def test_a_row_must_state_its_restitution():
    with pytest.raises(TypeError, match="restitution"):
        Model(name="bad", spec=ToyStroke, simulate=simulate_toy, validate=validate_toy, fields={})
    with pytest.raises(TypeError, match="restitution"):
        register(toy_row("bad", restitution=0.5))
    assert "bad" not in MODELS


def test_a_model_that_never_strikes_cannot_be_reversed_with_impacts():
    register(toy_row("silent", SilentToy, restitution=None))
    try:
        result = simulate_toy(SilentToy())
        with pytest.raises(ParameterError, match="silent stroke never strikes"):
            transforms.reverse(result)
    finally:
        del MODELS["silent"]


def test_a_language_flag_needs_a_field_to_read_it_with():
    row = dataclasses.replace(toy_row("odd"), flags=(Flag("x", "x", "?", language=True),))
    with pytest.raises(ValueError, match="no field of the model sets 'x'"):
        register(row)


def test_models_sharing_a_flag_must_read_it_alike():
    clash = Flag("theta0", "drop", "starting angle", language=True)  # bounce reads a float
    row = dataclasses.replace(toy_row("clash"), flags=(clash,))
    with pytest.raises(ValueError, match="--theta0 is read otherwise elsewhere"):
        register(row)
