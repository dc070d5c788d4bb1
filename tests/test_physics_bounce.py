"""The bounce engine against the closed-form solution for constant forcing."""

import math

import numpy as np
import pytest

from drumc.physics.engine import simulate
from drumc.physics.exact import exact_impacts
from drumc.physics.profiles import Constant
from drumc.physics.spec import BounceStroke
from drumc.physics.stick import MINIBALL, SNARE, STANDARD_GRAVITY, Drum


def _free(theta0=0.0, omega0=0.0, grip=0.0, c=0.86, length=6000):
    return BounceStroke(
        theta0=theta0,
        omega0=omega0,
        grip=Constant(grip),
        drum=Drum(height=SNARE.height, restitution=c),
        restore=None,
        rest_threshold=1e-3,
        length_samples=length,
    )


@pytest.mark.parametrize(
    ("theta0", "omega0", "grip", "c"),
    [(0.0, 0.0, 0.0, 0.86), (0.5, 0.0, 50.0, 0.86), (0.2, 3.0, 20.0, 0.9), (-0.1, -2.0, 0.0, 0.8)],
)
def test_first_30_impacts_match_closed_form(theta0, omega0, grip, c):
    spec = _free(theta0, omega0, grip, c)
    result = simulate(spec)
    alpha, beta = MINIBALL.gains
    times, speeds = exact_impacts(
        alpha * STANDARD_GRAVITY + beta * grip, theta0, omega0, result.floor, c, 30
    )
    assert len(result.impact_times) >= 30
    assert np.max(np.abs(result.impact_times[:30] - times)) < 1e-6
    np.testing.assert_allclose(result.impact_speeds[:30], speeds, rtol=1e-7)


def test_rebound_is_exactly_c_times_the_impact_speed():
    result = simulate(_free(c=0.7))
    rebounds = np.array(result.info["rebound_speeds"])
    flying = rebounds > 0
    assert np.array_equal(rebounds[flying], 0.7 * result.impact_speeds[flying])


def test_no_sample_below_the_drumhead_and_impacts_between_samples():
    result = simulate(_free(theta0=0.3))
    assert result.floor == pytest.approx(-0.2623, abs=1e-4)
    assert np.all(result.angles >= result.floor)
    # Impacts fall between samples (sub-sample precision), not on the 1 kHz grid.
    fractions = np.mod(result.impact_times * 1000, 1)
    assert np.any((fractions > 0.01) & (fractions < 0.99))


def test_samples_follow_the_first_integral_in_flight():
    spec = _free(theta0=0.4, grip=30.0, length=200)
    result = simulate(spec)
    alpha, beta = MINIBALL.gains
    A = alpha * STANDARD_GRAVITY + beta * 30.0
    t = np.arange(len(result.angles)) / 1000
    before = t < result.impact_times[0]
    # ω² / 2 = A (sin θ0 − sin θ) before the first impact, so the exact speed at each
    # sample matches a numerical derivative of the samples themselves.
    omega = -np.sqrt(2 * A * (math.sin(0.4) - np.sin(result.angles[before])))
    slope = np.gradient(result.angles[before], 1e-3)
    np.testing.assert_allclose(slope[5:-5], omega[5:-5], atol=2e-3)
