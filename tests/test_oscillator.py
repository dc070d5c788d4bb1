"""The Chapter 3 oscillator model against the closed-form damped oscillation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from drumc.errors import ParameterError
from drumc.physics.engine import simulate
from drumc.physics.profiles import Constant, Curve
from drumc.physics.spec import OscillatorStroke

K, D, M = 400.0, 2.0, 1.0
SIGMA = D / (2 * M)
OMEGA_D = math.sqrt(K / M - SIGMA**2)


def _free(y0, v0, tau, ref=0.0):
    """Underdamped y(τ), v(τ) from (y0, v0) about the reference ``ref`` (closed form)."""
    a, b = y0 - ref, (v0 + SIGMA * (y0 - ref)) / OMEGA_D
    e, c, s = np.exp(-SIGMA * tau), np.cos(OMEGA_D * tau), np.sin(OMEGA_D * tau)
    y = ref + e * (a * c + b * s)
    v = e * ((b * OMEGA_D - SIGMA * a) * c - (a * OMEGA_D + SIGMA * b) * s)
    return y, v


def _collisions(y0, bound, cor, t_end):
    """Collision times and speeds with y < bound, by scanning the closed form and brentq."""
    t0, y, v, times, speeds = 0.0, y0, 0.0, [], []
    while True:
        grid = np.arange(1e-9, t_end - t0, 1e-4)
        gaps = _free(y, v, grid)[0] - bound
        up = np.flatnonzero((gaps[:-1] < 0) & (gaps[1:] >= 0))
        if not up.size:
            return np.array(times), np.array(speeds)
        tau = brentq(
            lambda s, y=y, v=v: _free(y, v, s)[0] - bound, grid[up[0]], grid[up[0] + 1], xtol=1e-15
        )
        speed = _free(y, v, tau)[1]
        t0 += tau
        times.append(t0)
        speeds.append(speed)
        y, v = bound, -cor * speed


def test_fig11_collisions_match_the_closed_form():
    spec = OscillatorStroke(
        stiffness=Constant(K),
        damping=Constant(D),
        mass=M,
        y0=-4.0,
        constraint=0.1,
        restitution=0.4,
        length_samples=3000,
        rest_threshold=1e-6,
    )
    result = simulate(spec)
    times, speeds = _collisions(-4.0, 0.1, 0.4, 2.999)
    assert len(times) >= 4
    assert len(result.impact_times) == len(times)
    assert np.max(np.abs(result.impact_times - times)) < 1e-7
    np.testing.assert_allclose(result.impact_speeds, speeds, rtol=1e-6)
    assert np.all(result.angles <= 0.1)
    t = np.arange(3000) / 1000
    before = t < times[0]
    np.testing.assert_allclose(result.angles[before], _free(-4.0, 0.0, t[before])[0], atol=1e-8)


def test_a_hit_message_moves_the_reference_for_its_duration():
    spec = OscillatorStroke(
        stiffness=Constant(K),
        damping=Constant(D),
        hits=((0.1, 1.0),),
        hit_duration=0.02,
        length_samples=300,
    )
    result = simulate(spec)
    t = np.arange(300) / 1000
    assert np.all(result.angles[t <= 0.1] == 0.0)
    during = (t > 0.1) & (t <= 0.12)
    expected = _free(0.0, 0.0, t[during] - 0.1, ref=1.0)[0]
    np.testing.assert_allclose(result.angles[during], expected, atol=1e-9)


def test_a_lower_constraint_is_the_drumhead_convention():
    spec = OscillatorStroke(y0=4.0, constraint=-0.1, constraint_side="lower", length_samples=2000)
    result = simulate(spec)
    assert result.floor == -0.1
    assert np.all(result.angles >= -0.1)
    mirrored = simulate(OscillatorStroke(y0=-4.0, constraint=0.1, length_samples=2000))
    np.testing.assert_allclose(result.impact_times, mirrored.impact_times, atol=1e-12)
    np.testing.assert_allclose(result.angles, -mirrored.angles, atol=1e-9)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"mass": 0.0}, "mass must be > 0"),
        ({"restitution": -0.4}, "magnitude c"),
        ({"y0": 0.5, "constraint": 0.1}, "y0 must be <= the constraint"),
        ({"constraint_side": "left"}, "constraint_side must be"),
        ({"hits": ((-1.0, 1.0),)}, "hit time must be >= 0"),
        ({"stiffness": Constant(-1.0)}, r"stiffness must be >= 0 .* got -1 at u = 0"),
        # Negative only for a moment, between two grid points, right after a step.
        (
            {"damping": Curve(((0.0, 2.0), (0.5004, -3.0), (0.5006, 2.0)), ("step", "step"))},
            r"damping must be >= 0 .* got -3 at u = 0.5",
        ),
    ],
)
def test_oscillator_parameters_are_checked(changes, message):
    with pytest.raises(ParameterError, match=message):
        simulate(OscillatorStroke(**changes))


@settings(max_examples=40, deadline=None)
@given(
    k=st.floats(1.0, 2000.0),
    d=st.floats(0.0, 40.0),
    y0=st.floats(-5.0, 0.1),
    # Speeds like 1e-165 only make scipy's error estimate underflow (0/0); not physics.
    v0=st.floats(-50.0, 50.0).filter(lambda v: v == 0 or abs(v) > 1e-9),
    cor=st.floats(0.05, 1.0),
    hits=st.lists(st.tuples(st.floats(0.0, 1.5), st.floats(-3.0, 3.0)), max_size=4),
    side=st.sampled_from(["upper", "lower"]),
)
def test_random_oscillators_respect_the_constraint(k, d, y0, v0, cor, hits, side):
    bound = 0.1 if side == "upper" else -0.1
    y0 = y0 if side == "upper" else -y0
    spec = OscillatorStroke(
        stiffness=Curve(((0.0, k), (1.0, k / 2))),
        damping=Constant(d),
        traversal=1.5,
        y0=y0,
        v0=v0,
        constraint=bound,
        restitution=cor,
        hits=tuple(hits),
        constraint_side=side,
        length_samples=1500,
    )
    result = simulate(spec)
    assert np.all(np.isfinite(result.angles))
    if side == "upper":
        assert np.all(result.angles <= bound)
    else:
        assert np.all(result.angles >= bound)
    assert np.all(np.diff(result.impact_times) > 0)
