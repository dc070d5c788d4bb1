"""Resting contact on the drumhead and lift-off when the net torque reverses."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drumc.errors import ParameterError
from drumc.physics.engine import simulate
from drumc.physics.profiles import Constant, Curve, Pulse
from drumc.physics.spec import BounceStroke
from drumc.physics.stick import MINIBALL, STANDARD_GRAVITY

ALPHA, BETA = MINIBALL.gains


def test_bounces_die_into_resting_contact_on_the_head():
    result = simulate(BounceStroke(theta0=0.2, restore=None, length_samples=4000))
    last = result.impact_times[-1]
    t = np.arange(4000) / 1000
    after = result.angles[t > last]
    assert after.size > 1000
    assert np.all(after == result.floor)
    # The last rebound would have been slower than the threshold; the one before not.
    rebounds = 0.86 * result.impact_speeds
    assert rebounds[-1] < 0.05 <= rebounds[-2]


def test_pressing_harder_while_resting_changes_nothing():
    grip = Curve(((0.0, 0.0), (2.5, 0.0), (2.6, 200.0)))
    pressed = simulate(BounceStroke(grip=grip, restore=None, length_samples=4000))
    free = simulate(BounceStroke(restore=None, length_samples=4000))
    assert free.impact_times[-1] < 2.5
    assert np.array_equal(pressed.angles, free.angles)


def _liftoff_reference(t_lift, t_end, accel):
    """Independent flight from rest on the head, integrated by plain solve_ivp."""
    floor = -np.arcsin(0.07 / 0.27)

    def rhs(t, y):
        return [y[1], -np.cos(y[0]) * accel(t)]

    ts = np.arange(np.ceil(t_lift * 1000), t_end * 1000) / 1000
    sol = solve_ivp(rhs, (t_lift, ts[-1]), [floor, 0.0], t_eval=ts, rtol=1e-12, atol=1e-14)
    return ts, sol.y[0]


def test_lift_off_when_gravity_reverses():
    gravity = Curve(((0.0, 9.8), (2.0, -9.8)), ("step",))
    result = simulate(BounceStroke(gravity=gravity, restore=None, length_samples=2300))
    assert result.impact_times[-1] < 1.9
    t = np.arange(2300) / 1000
    assert np.all(result.angles[(t > result.impact_times[-1]) & (t <= 2.0)] == result.floor)
    ts, ref = _liftoff_reference(2.0, 2.3, lambda s: ALPHA * -STANDARD_GRAVITY)
    np.testing.assert_allclose(result.angles[-len(ts) :], ref, atol=1e-8)


def test_lift_off_time_located_on_a_grip_ramp():
    # Net acceleration α g + β a(t) crosses zero at a = −α g / β on the ramp 0 → −200 m/s².
    grip = Curve(((0.0, 0.0), (2.0, 0.0), (3.0, -200.0)))
    result = simulate(BounceStroke(grip=grip, restore=None, length_samples=3000))
    t_lift = 2.0 + (ALPHA * STANDARD_GRAVITY / BETA) / 200.0
    t = np.arange(3000) / 1000
    on_head = result.angles == result.floor
    assert np.all(on_head[(t > result.impact_times[-1]) & (t <= t_lift)])
    assert not np.any(on_head[t > t_lift + 0.02])

    def accel(s):
        return ALPHA * STANDARD_GRAVITY + BETA * (-200.0 * (s - 2.0))

    ts, ref = _liftoff_reference(t_lift, 3.0, accel)
    np.testing.assert_allclose(result.angles[-len(ts) :], ref, atol=1e-8)


@pytest.mark.parametrize("omega0", [-3.0, -1e-6])
def test_start_on_the_head_moving_down_is_refused(omega0):
    # A stick resting on the head cannot be moving into it: an "impact at t = 0"
    # would report a hit no motion produced (and hide the motor's jump from rest).
    floor = -np.arcsin(0.07 / 0.27)
    spec = BounceStroke(theta0=floor, omega0=omega0, restore=None, length_samples=500)
    with pytest.raises(ParameterError, match="starts on the drumhead .* moving into it"):
        simulate(spec)


def test_start_on_the_head_at_rest_or_lifting_is_fine():
    floor = -np.arcsin(0.07 / 0.27)
    for omega0 in (0.0, 2.0):
        result = simulate(BounceStroke(theta0=floor, omega0=omega0, length_samples=1500))
        assert result.angles.min() >= floor


def test_a_microsecond_kick_lifts_the_resting_stick_and_it_lands_again():
    # Gravity turns upward for 5 µs every 0.5 s from t = 2 s, after the bounce has died.
    gravity = Constant(9.8) + Pulse(period=0.5, duty=1e-5, amplitude=-100.0, start=2.0)
    result = simulate(BounceStroke(gravity=gravity, restore=None, length_samples=4000))
    kicks = np.array([2.0, 2.5, 3.0, 3.5])
    late = result.impact_times[result.impact_times > 1.9]
    assert len(late) == len(kicks)
    # Net upward acceleration a1 ∝ 90.2 for τ = 5 µs, then a2 ∝ 9.8 down (cos θ is
    # constant over the ~1e-12 rad lift): two parabolas land τ (1 + r (1 + √(1 + 1/r)))
    # after the kick starts, r = a1 / a2.
    r = 90.2 / 9.8
    lag = 5e-6 * (1 + r * (1 + np.sqrt(1 + 1 / r)))
    np.testing.assert_allclose(late - kicks, lag, rtol=1e-3)
    assert np.all(result.angles >= result.floor)
