"""The end of a stroke: restoring sigmoid, its triggers and its continuity."""

import numpy as np
import pytest

from drumc.errors import ParameterError
from drumc.physics.engine import simulate
from drumc.physics.profiles import Constant
from drumc.physics.restore import dips_below, quintic, smoothstep
from drumc.physics.spec import BounceStroke, Restore, SigmoidStroke


def _one_sided(angles, k, side, n=8):
    """Value and slope at sample k from a cubic fitted to n samples on one side (1 kHz)."""
    idx = np.arange(k - n, k) if side < 0 else np.arange(k + 1, k + 1 + n)
    fit = np.polynomial.Polynomial.fit(idx / 1000, angles[idx], 3)
    return fit(k / 1000), fit.deriv()(k / 1000)


def _assert_smooth_at(result, t_switch):
    k = int(round(t_switch * 1000))
    (v0, s0), (v1, s1) = _one_sided(result.angles, k, -1), _one_sided(result.angles, k, +1)
    assert abs(v0 - v1) < 1e-5
    assert abs(s0 - s1) < 0.05  # rad/s; the flight speed there is several rad/s


def test_restore_mid_flight_is_continuous_in_angle_and_speed():
    spec = BounceStroke(theta0=0.4, restore=Restore(target=0.1, duration=0.4, at=0.0905))
    result = simulate(spec)
    assert result.info["restore"] == "at"
    assert result.info["restore_start"] == 0.0905
    assert len(result.impact_times) == 0
    _assert_smooth_at(result, 0.0905)
    t = np.arange(5000) / 1000
    assert np.all(result.angles[t >= 0.4905] == 0.1)


def test_restore_after_impacts_starts_at_the_rebound():
    result = simulate(BounceStroke(restore=Restore(duration=0.3, after_impacts=3)))
    assert len(result.impact_times) == 3
    assert result.info["restore_start"] == result.impact_times[-1]
    assert result.angles[-1] == 0.0
    assert np.all(result.angles >= result.floor)


def test_restore_when_the_stick_comes_to_rest():
    result = simulate(BounceStroke(theta0=0.1))
    assert result.info["restore"] == "rest"
    t_s = result.info["restore_start"]
    assert t_s == result.impact_times[-1]
    t = np.arange(5000) / 1000
    held = result.angles[(t > t_s) & (t < t_s + 0.5)]
    assert np.all(np.diff(held) >= 0)  # a monotone rise from the head to level
    assert result.angles[-1] == 0.0


def test_falling_fast_at_the_requested_time_moves_the_switch_to_the_rebound():
    free = simulate(BounceStroke(restore=None, length_samples=1000))
    t_hit = free.impact_times[0]
    spec = BounceStroke(restore=Restore(duration=0.3, at=t_hit - 0.004), length_samples=1000)
    result = simulate(spec)
    assert result.info["restore"] == "next rebound"
    assert result.info["restore_start"] == pytest.approx(t_hit, abs=1e-12)
    assert np.all(result.angles >= result.floor)


def test_a_stroke_too_short_to_come_to_rest_is_restored_by_its_end():
    result = simulate(BounceStroke(theta0=0.5, length_samples=1200))
    assert result.info["restore"] in ("end of stroke", "next rebound", "last rebound")
    assert result.info["restore_start"] + result.info["restore_duration"] <= 1.199 + 1e-12
    assert result.angles[-1] == 0.0
    assert np.all(result.angles >= result.floor)
    assert np.max(np.abs(np.diff(result.angles))) < 0.02


def test_quintic_matches_the_state_at_the_switch_and_the_target():
    path = quintic(-0.2, 3.0, 0.1, 0.5)
    d = path.deriv()
    assert path(0) == pytest.approx(-0.2) and d(0) / 0.5 == pytest.approx(3.0)
    assert path(1) == pytest.approx(0.1) and d(1) == pytest.approx(0.0, abs=1e-12)
    assert path.deriv(2)(0) == pytest.approx(0.0, abs=1e-12)
    assert path.deriv(2)(1) == pytest.approx(0.0, abs=1e-12)
    assert not dips_below(path, -0.2)
    assert dips_below(quintic(-0.2, -3.0, 0.1, 0.5), -0.2)


@pytest.mark.parametrize(
    ("restore", "message"),
    [
        (Restore(duration=9.0), "restore duration must be in"),
        (Restore(target=-0.5), "restore target must be >= theta_max"),
        (Restore(at=1.0, after_impacts=2), "either 'at' or 'after_impacts'"),
        (Restore(after_impacts=0), "after_impacts must be an integer >= 1"),
    ],
)
def test_restore_parameters_are_checked(restore, message):
    with pytest.raises(ParameterError, match=message):
        simulate(BounceStroke(restore=restore))


def test_sigmoid_stroke_is_a_smoothstep_between_its_ends():
    result = simulate(SigmoidStroke(start=-0.2, end=0.4, length_samples=101))
    u = np.arange(101) / 100
    np.testing.assert_allclose(result.angles, -0.2 + 0.6 * (10 * u**3 - 15 * u**4 + 6 * u**5))
    assert result.angles[0] == -0.2 and result.angles[-1] == pytest.approx(0.4)
    assert smoothstep(np.array([0.5]))[0] == 0.5


FLOOR = -np.arcsin(0.07 / 0.27)


def test_thrown_down_with_no_rebound_yet_the_restore_waits_for_the_first_impact():
    spec = BounceStroke(
        theta0=0.5, omega0=-8.0, length_samples=300, restore=Restore(target=0.0, duration=0.25)
    )
    result = simulate(spec)
    assert result.info["restore"] == "first impact"
    assert result.info["restore_start"] == result.impact_times[0]
    assert result.info["restore_duration"] == pytest.approx(0.299 - result.impact_times[0])
    assert result.angles[-1] == 0.0
    assert np.all(result.angles >= result.floor)


def test_a_stroke_that_never_lands_is_left_unrestored_rather_than_pushed_through_the_head():
    # Gravity reversed: the stick is thrown down, slows and turns back just above the
    # head.  At the latest switch time it is still falling fast, so a restore onto the
    # head would overshoot it, and no rebound ever comes.
    spec = BounceStroke(
        theta0=0.24,
        omega0=-14.0,
        gravity=Constant(-50.0),
        length_samples=100,
        restore=Restore(target=FLOOR, duration=0.05),
    )
    result = simulate(spec)
    assert result.info["restore"] == "none"
    assert result.impact_times.size == 0
    assert np.all(result.angles > result.floor)
    free = simulate(
        BounceStroke(
            theta0=0.24, omega0=-14.0, gravity=Constant(-50.0), length_samples=100, restore=None
        )
    )
    # Equal up to the stepper's restart at the latest switch time.
    np.testing.assert_allclose(result.angles, free.angles, atol=1e-9)
