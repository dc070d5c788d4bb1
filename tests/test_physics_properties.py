"""Property tests over random strokes: the floor, finiteness, ordered impacts, continuity."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drumc.physics.engine import simulate
from drumc.physics.profiles import Constant, Curve, Pulse
from drumc.physics.spec import BounceStroke, Restore
from drumc.physics.stick import Drum, Stick

FLOOR_MARGIN = 1e-12

finite = {"allow_nan": False, "allow_infinity": False}


@st.composite
def grips(draw):
    kind = draw(st.sampled_from(["constant", "curve", "pulse"]))
    if kind == "constant":
        return Constant(draw(st.floats(-60, 250, **finite)))
    if kind == "pulse":
        return Pulse(
            period=draw(st.floats(0.05, 1.0)),
            duty=draw(st.floats(0.01, 1.0)),
            amplitude=draw(st.floats(-60, 250, **finite)),
            phase=draw(st.floats(0, 0.5)),
        )
    times = sorted(set(draw(st.lists(st.floats(0, 3), min_size=2, max_size=5))))
    if len(times) < 2:
        times = [0.0, 1.0]
    values = draw(st.lists(st.floats(-60, 250, **finite), min_size=len(times), max_size=len(times)))
    shapes = draw(
        st.lists(
            st.sampled_from(["linear", "step"]), min_size=len(times) - 1, max_size=len(times) - 1
        )
    )
    return Curve(tuple(zip(times, values, strict=True)), tuple(shapes))


@st.composite
def strokes(draw):
    pivot = draw(st.floats(0.15, 0.35))
    stick = Stick(
        length=pivot + draw(st.floats(0.05, 0.3)),
        pivot=pivot,
        com=draw(st.floats(0.01, 0.15)),
        thumb=draw(st.floats(0.0, 0.05)),
        mass=draw(st.floats(0.01, 0.1)),
    )
    drum = Drum(height=draw(st.floats(0.02, 0.9)) * pivot, restitution=draw(st.floats(0.05, 1.0)))
    floor = drum.theta_max(stick)
    length = draw(st.integers(110, 2500))
    restore = draw(
        st.one_of(
            st.none(),
            st.builds(Restore, target=st.floats(floor, 0.5), duration=st.floats(0.01, 0.049)),
            st.builds(Restore, duration=st.floats(0.01, 0.049), at=st.floats(0, 3)),
            st.builds(Restore, duration=st.floats(0.01, 0.049), after_impacts=st.integers(1, 5)),
        )
    )
    return BounceStroke(
        stick=stick,
        drum=drum,
        theta0=draw(st.floats(floor, 1.2)),
        omega0=draw(st.floats(-10, 10)),
        grip=draw(grips()),
        length_samples=length,
        restore=restore,
        rate=draw(st.sampled_from([1000, 1000, 500, 2000])),
    )


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(strokes())
def test_random_strokes_stay_above_the_head_and_are_well_formed(spec):
    result = simulate(spec)
    angles = result.angles
    assert angles.shape == (spec.length_samples,)
    assert np.all(np.isfinite(angles))
    assert np.all(angles >= result.floor - FLOOR_MARGIN)
    times = result.impact_times
    assert np.all(np.diff(times) > 0)
    assert np.all((times >= 0) & (times <= (spec.length_samples - 1) / spec.rate))
    assert np.all(result.impact_speeds >= 0)
    assert len(result.impact_speeds) == len(times)
    if spec.restore is not None and result.info["restore"] != "none":
        assert angles[-1] == spec.restore.target
        k = int(np.searchsorted(np.arange(len(angles)) / spec.rate, result.info["restore_start"]))
        if 0 < k < len(angles) and not result.info.get("restore_overshoots"):
            # θs lies between samples k − 1 and k: no higher than max(θs, target).
            top = max(angles[k - 1], angles[k], spec.restore.target)
            assert angles[k:].max() <= top + 1e-9
