"""The end of a stroke: restoring sigmoid, its triggers and its continuity."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drumc.errors import ParameterError
from drumc.physics.engine import simulate
from drumc.physics.profiles import Constant, Pulse
from drumc.physics.restore import dips_below, overshoot_margin, quintic, smoothstep
from drumc.physics.spec import BounceStroke, Restore, SigmoidStroke


def rises_above(path, ceiling: float) -> bool:
    """Whether ``path`` goes above ``ceiling`` anywhere on u in [0, 1] (beyond rounding)."""
    return dips_below(-path, -ceiling)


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


def _assert_no_overshoot(result):
    """From the switch on: monotone to the target, within [floor, max(θs, target)]."""
    k = int(np.searchsorted(np.arange(len(result.angles)) / 1000, result.info["restore_start"]))
    tail = result.angles[k:]
    target = result.spec.restore.target
    step = np.diff(tail) * np.sign(target - tail[0])
    assert np.all(step >= -1e-12)
    assert tail.max() <= max(tail[0], target) + 1e-12 and tail.min() >= result.floor


def test_restore_after_impacts_waits_in_the_rebound_until_it_can_rise_without_overshoot():
    spec = BounceStroke(restore=Restore(duration=0.3, after_impacts=3))
    result = simulate(spec)
    assert len(result.impact_times) == 3
    t_hit, t_s = result.impact_times[-1], result.info["restore_start"]
    assert result.info["restore_requested"] == t_hit
    # The rebound leaves at c·speed, far too fast for a 0.3 s path to level to stop
    # short of it; the physics runs on until the flight has slowed enough.
    free = simulate(dataclasses.replace(spec, restore=None))
    k = int(t_s * 1000)
    np.testing.assert_allclose(result.angles[: k + 1], free.angles[: k + 1], atol=1e-9)
    assert t_hit < t_s < free.impact_times[3]
    # It switches at the first moment the quintic no longer overshoots: margin zero.
    omega = np.gradient(free.angles, 1 / 1000)[k]
    assert overshoot_margin(result.angles[k], omega, 0.0, 0.3) == pytest.approx(0.0, abs=0.01)
    assert result.info["restore_duration"] == 0.3
    _assert_smooth_at(result, t_s)
    _assert_no_overshoot(result)
    assert result.angles[-1] == 0.0


def test_pulse_forced_to_restore_mid_rebound_stays_below_its_target():
    # The Fig. 28 stroke never rests; the forced switch lands in a fast rise.  The
    # quintic from there would have coasted ~0.15 rad past level.
    spec = BounceStroke(grip=Pulse(0.4, 0.05, 189.0))
    result = simulate(spec)
    assert result.info["restore"] == "end of stroke"
    t_req, t_s = result.info["restore_requested"], result.info["restore_start"]
    assert t_req == 4.499 and t_req < t_s < 4.999 - 0.25
    assert result.info["restore_duration"] == pytest.approx(4.999 - 0.01 - t_s)
    assert np.all(result.angles[-10:] == 0.0)
    theta, omega = result.angles[4499], (result.angles[4500] - result.angles[4498]) / 2e-3
    assert rises_above(quintic(theta, omega, 0.0, 0.5), 0.1)  # what the old rule did
    _assert_smooth_at(result, t_s)
    _assert_no_overshoot(result)


def test_a_flight_that_never_slows_keeps_the_requested_switch():
    # Gravity reversed: the stick keeps rising, so no wait can help; the one case
    # where the documented rule lets the restore overshoot.
    spec = BounceStroke(
        omega0=1.0,
        gravity=Constant(-5.0),
        length_samples=500,
        restore=Restore(duration=0.2, at=0.1),
    )
    result = simulate(spec)
    assert result.info["restore"] == "at" and result.info["restore_start"] == 0.1
    assert "restore_requested" not in result.info
    assert result.info["restore_overshoots"]
    assert result.angles.max() > result.angles[100] + 0.01 and result.angles[-1] == 0.0
    _assert_smooth_at(result, 0.1)


@settings(max_examples=300, deadline=None)
@given(
    theta=st.floats(-0.26, 0.6),
    omega=st.floats(-10, 10),
    target=st.floats(-0.26, 0.6),
    duration=st.floats(0.01, 1.0),
)
def test_overshoot_margin_agrees_with_the_roots_of_the_path(theta, omega, target, duration):
    path = quintic(theta, omega, target, duration)
    margin = overshoot_margin(theta, omega, target, duration)
    if abs(margin) > 1e-6:
        assert (margin < 0) == rises_above(path, max(theta, target))


def test_restore_when_the_stick_comes_to_rest():
    result = simulate(BounceStroke(theta0=0.1))
    assert result.info["restore"] == "rest"
    t_s = result.info["restore_start"]
    assert t_s == result.impact_times[-1]
    t = np.arange(5000) / 1000
    held = result.angles[(t > t_s) & (t < t_s + 0.5)]
    assert np.all(np.diff(held) >= 0)  # a monotone rise from the head to level
    assert result.angles[-1] == 0.0


def test_falling_fast_at_the_requested_time_moves_the_switch_past_the_rebound():
    free = simulate(BounceStroke(restore=None, length_samples=1000))
    t_hit = free.impact_times[0]
    spec = BounceStroke(restore=Restore(duration=0.3, at=t_hit - 0.004), length_samples=1000)
    result = simulate(spec)
    assert result.info["restore"] == "next rebound"
    assert result.info["restore_requested"] == pytest.approx(t_hit, abs=1e-12)
    assert t_hit < result.info["restore_start"] < free.impact_times[1]
    assert np.all(result.angles >= result.floor)
    _assert_no_overshoot(result)


def test_a_stroke_too_short_to_come_to_rest_is_restored_by_its_end():
    result = simulate(BounceStroke(theta0=0.5, length_samples=1200))
    assert result.info["restore"] in ("end of stroke", "next rebound", "last rebound")
    assert result.info["restore_start"] + result.info["restore_duration"] <= 1.199 + 1e-12
    assert result.angles[-1] == 0.0
    assert np.all(result.angles >= result.floor)
    assert np.max(np.abs(np.diff(result.angles))) < 0.02
    _assert_no_overshoot(result)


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
