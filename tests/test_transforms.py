import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline, PchipInterpolator
from synthetic import FLOOR, bounce, bounce_path, ramp

from drumc import transforms
from drumc.errors import ParameterError
from drumc.physics.spec import BounceStroke, StrokeResult


def test_stretch_scales_impacts_and_follows_the_analytic_path():
    r = bounce()
    s = transforms.stretch(r, 2.0)
    assert len(s.angles) == 2000
    np.testing.assert_allclose(s.impact_times, 2 * r.impact_times)
    np.testing.assert_allclose(s.impact_speeds, r.impact_speeds / 2)
    # Sample j of the stretched stroke is the original path at j / (rate · 2).
    exact, _, _ = bounce_path(np.arange(2000) / 2000.0)
    assert np.max(np.abs(s.angles - exact)) < 2e-4


def test_stretch_keeps_impact_corners_sharp():
    r = bounce()
    s = transforms.stretch(r, 3.0)
    # At each stretched impact time the interpolant is at the head, and its
    # neighbours rise on both sides (a V, not a rounded bottom).
    exact, _, _ = bounce_path(np.arange(3000) / 3000.0)
    near = np.rint(s.impact_times[:3] * 1000).astype(int)
    np.testing.assert_allclose(s.angles[near], exact[near], atol=2e-4)


def test_stretch_never_rings_below_the_head_where_a_cubic_spline_would():
    r = bounce(g=200.0, c=0.8)
    t = np.arange(len(r.angles)) / 1000
    fine = np.arange(5 * len(r.angles)) / 5000
    assert CubicSpline(t, r.angles)(fine).min() < FLOOR - 5e-7  # the trap exists
    s = transforms.stretch(r, 5.0)
    assert s.angles.min() >= FLOOR
    assert s.angles.max() <= r.angles.max()


def test_stretch_equals_scipy_pchip_on_each_flight_segment():
    r = bounce(n=800, g=120.0, c=0.7)
    factor = 1.37
    s = transforms.stretch(r, factor)
    t_new = np.minimum(np.arange(len(s.angles)) / (1000 * factor), 0.799)
    t = np.arange(800) / 1000
    bounds = np.concatenate([[0.0], r.impact_times, [t[-1]]])
    expected = np.empty_like(t_new)
    for i, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
        inside = (t > lo + 1e-9) & (t < hi - 1e-9)
        x = np.concatenate([[lo], t[inside], [hi]])
        y = np.concatenate([[FLOOR if i else r.angles[0]], r.angles[inside], [FLOOR]])
        if i == len(bounds) - 2:
            y[-1] = r.angles[-1]
        want = (t_new >= lo) & (t_new <= hi)
        expected[want] = PchipInterpolator(x, y)(t_new[want])
    np.testing.assert_allclose(s.angles, expected, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(factor=st.floats(0.05, 8.0), g=st.floats(5.0, 400.0), c=st.floats(0.1, 0.95))
def test_stretch_stays_within_floor_and_peak(factor, g, c):
    r = bounce(n=600, g=g, c=c)
    s = transforms.stretch(r, factor)
    assert len(s.angles) == max(1, round(600 * factor))
    assert s.angles.min() >= FLOOR
    assert s.angles.max() <= r.angles.max() + 1e-12


def test_stretch_rejects_absurd_factors():
    with pytest.raises(ParameterError, match=r"stretch factor must be in \[0.001, 1000\]"):
        transforms.stretch(bounce(), 0.0)
    with pytest.raises(ParameterError, match="finite"):
        transforms.stretch(bounce(), math.nan)


def test_change_range_by_hand():
    angles = np.array([-0.25, 0.0, 0.25, -0.25])
    r = StrokeResult(
        angles,
        np.array([0.0025]),
        np.array([3.0]),
        np.zeros(4),
        BounceStroke(length_samples=4),
        -0.25,
    )
    out = transforms.change_range(r, -0.25, 0.75)  # span 0.5 → 1.0: scale 2
    np.testing.assert_allclose(out.angles, [-0.25, 0.25, 0.75, -0.25])
    np.testing.assert_allclose(out.impact_speeds, [6.0])
    np.testing.assert_allclose(out.impact_times, [0.0025])
    assert out.floor == -0.25


def test_change_range_of_a_floorless_stroke_uses_its_lowest_sample():
    out = transforms.change_range(ramp(0.2, 0.6, n=5), 0.1, 0.3)
    np.testing.assert_allclose(out.angles, [0.1, 0.15, 0.2, 0.25, 0.3])


def test_change_range_rejects_inverted_range():
    with pytest.raises(ParameterError, match="lo < hi"):
        transforms.change_range(bounce(), 0.5, 0.1)


def test_reverse_mirrors_impacts_and_uses_rebound_speed():
    r = bounce(n=1001, c=0.6)
    out = transforms.reverse(r)
    np.testing.assert_array_equal(out.angles, r.angles[::-1])
    np.testing.assert_allclose(out.impact_times, (1.0 - r.impact_times)[::-1])
    np.testing.assert_allclose(out.impact_speeds, 0.6 * r.impact_speeds[::-1])
    assert np.all(np.diff(out.impact_times) > 0)


def test_reverse_twice_is_the_identity():
    r = bounce(c=0.5)
    twice = transforms.reverse(transforms.reverse(r))
    np.testing.assert_array_equal(twice.angles, r.angles)
    np.testing.assert_allclose(twice.impact_times, r.impact_times)
    np.testing.assert_allclose(twice.impact_speeds, r.impact_speeds)


def test_reverse_uses_recorded_rebounds_and_drops_the_lift_off_from_rest():
    r = bounce(n=1001, c=0.6)
    k = len(r.impact_speeds)
    rebounds = 0.6 * r.impact_speeds
    rebounds[-1] = 0.0  # the last impact ended in resting contact
    r = replace(r, info={"rebound_speeds": rebounds})
    out = transforms.reverse(r)
    assert len(out.impact_times) == k - 1
    np.testing.assert_allclose(out.impact_times, (1.0 - r.impact_times[:-1])[::-1])
    np.testing.assert_allclose(out.impact_speeds, rebounds[:-1][::-1])
    np.testing.assert_allclose(out.info["rebound_speeds"], r.impact_speeds[:-1][::-1])


def test_stretch_and_range_scale_recorded_rebounds_like_impact_speeds():
    r = bounce()
    r = replace(r, info={"rebound_speeds": 0.6 * r.impact_speeds})
    s = transforms.stretch(r, 2.0)
    np.testing.assert_allclose(s.info["rebound_speeds"], 0.3 * r.impact_speeds)
    c = transforms.change_range(r, FLOOR, FLOOR + 2 * (0.3 - FLOOR))
    np.testing.assert_allclose(c.info["rebound_speeds"], 1.2 * r.impact_speeds)
