"""Stick and drum presets (Table 1, Eq. 18) and parameter validation messages."""

import math

import pytest

from drumc.errors import DrumcError, ParameterError
from drumc.physics.engine import simulate
from drumc.physics.profiles import Constant, Curve, Pulse
from drumc.physics.spec import BounceStroke
from drumc.physics.stick import MINIBALL, MINIBALL_EQ18_PRINTED, SNARE, Drum, Stick


def test_table1_geometry_by_hand():
    # D = 3x² − 3xL + L² = 0.2187 − 0.3159 + 0.1521 = 0.0549 for x = 0.27, L = 0.39.
    alpha, beta = MINIBALL.gains
    assert alpha == pytest.approx(3 * 0.075 / 0.0549, rel=1e-12)
    assert beta == pytest.approx(3 * 0.01 / 0.0549, rel=1e-12)
    assert SNARE.theta_max(MINIBALL) == pytest.approx(-0.2623, abs=5e-5)


def test_eq15_with_table1_is_not_the_printed_eq18():
    alpha, beta = MINIBALL.gains
    # Eq. 15 with Table 1: θ'' = −cos θ (0.735 + 0.01 a)/0.0183, to the digits printed.
    assert alpha * 9.8 == pytest.approx(0.735 / 0.0183, rel=2e-3)
    assert beta == pytest.approx(0.01 / 0.0183, rel=2e-3)
    printed_alpha, printed_beta = MINIBALL_EQ18_PRINTED.gains
    assert printed_alpha * 9.8 == pytest.approx(0.735 / 0.0714, rel=1e-12)
    assert printed_beta == pytest.approx(0.001 / 0.0714, rel=1e-12)


def test_the_printed_preset_drives_the_engine():
    fast = simulate(BounceStroke(restore=None, length_samples=1000))
    slow = simulate(BounceStroke(stick=MINIBALL_EQ18_PRINTED, restore=None, length_samples=1000))
    # Same drop under a smaller gain: θ'' = −A cos θ runs time at the rate √A, so the
    # first impact comes later by √(A_geometric / A_printed).
    ratio = math.sqrt(MINIBALL.gains[0] / MINIBALL_EQ18_PRINTED.gains[0])
    assert slow.impact_times[0] == pytest.approx(fast.impact_times[0] * ratio, rel=1e-8)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: Stick(0.39, 0.39, 0.075, 0.01, 0.0373), "pivot must lie on the stick"),
        (lambda: Stick(0.39, 0.27, 0.075, 0.01, 0.0), "stick mass must be > 0 kg"),
        (lambda: Stick(float("nan"), 0.27, 0.075, 0.01, 0.0373), "stick length must be a finite"),
        (lambda: Drum(0.07, 1.5), r"restitution must be in \(0, 1\], got 1.5"),
        (lambda: Drum(0.07, 0.0), r"restitution must be in \(0, 1\]"),
        (lambda: Drum(0.0, 0.86), "drum height"),
        (lambda: Drum(0.3, 0.86).theta_max(MINIBALL), "drum height must be below the pivot"),
        (lambda: Pulse(0.4, 0.0, 189.0), "pulse duty must be in"),
        (lambda: Curve(((0.0, 1.0), (0.0, 2.0))), "curve times must increase"),
        (lambda: simulate(BounceStroke(theta0=-0.3)), "theta0 must be >= the drumhead angle"),
        (lambda: simulate(BounceStroke(rest_threshold=0.0)), "rest_threshold must be > 0"),
        (lambda: simulate(BounceStroke(length_samples=1)), "length_samples must be an integer"),
        (lambda: simulate(BounceStroke(omega0=math.inf)), "omega0 must be a finite number"),
        (lambda: simulate("single"), "not a stroke specification"),
        (lambda: simulate(BounceStroke(grip=100.0)), "grip must be a profile"),
    ],
)
def test_invalid_parameters_name_the_parameter_and_range(build, message):
    with pytest.raises(ParameterError, match=message) as info:
        build()
    assert isinstance(info.value, DrumcError)


def test_negative_restitution_explains_the_sign_convention():
    with pytest.raises(ParameterError) as info:
        Drum(0.07, -0.86)
    text = info.value.format()
    assert "magnitude" in text and "0.86" in text and "−c·ω_before" in text


def test_time_varying_gravity_is_allowed():
    gravity = Curve(((0.0, 9.8), (1.0, 30.0)))
    result = simulate(BounceStroke(gravity=gravity, grip=Constant(0.0), length_samples=2000))
    assert result.impact_times.size > 0
