"""The least-squares fit, against hand-computed bounces and the closed-form solution."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from drumc.errors import ParameterError
from drumc.fit import FitError
from drumc.fit.model import FitSetup, pair, restitution_from_intervals
from drumc.fit.solve import fit_onsets
from drumc.fit.start import geometric_start, series
from drumc.physics.stick import MINIBALL, STANDARD_GRAVITY

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
from recordings import exact_stroke  # noqa: E402


def geometric_onsets(c, grip=30.0, v1=0.2, latency=0.0123, n=20):
    """A free bounce under a constant downward acceleration A, by hand: the drop from
    rest lasts v1/A and the flights 2·v1·c^k/A, a geometric series of ratio c."""
    alpha, beta = MINIBALL.gains
    accel = alpha * STANDARD_GRAVITY + beta * grip
    flights = 2 * v1 * c ** np.arange(1, n) / accel
    return latency + v1 / accel + np.concatenate([[0.0], np.cumsum(flights)])


@pytest.mark.parametrize("c", [0.86, 0.7])
def test_the_fit_recovers_c_from_an_exact_geometric_series(c):
    # A head level with the pivot (drum height ~0): cos θ stays 1 to within 1e-7 over
    # bounces of 1e-3 rad, so the engine's bounce is the hand-computed one.
    times = geometric_onsets(c)
    fit = fit_onsets(times, FitSetup(drum_height=1e-6, rest_threshold=1e-3))
    assert fit.restitution == pytest.approx(c, abs=1e-6)
    assert fit.latency == pytest.approx(0.0123, abs=1e-6)
    assert fit.rms < 1e-7


def test_restitution_from_intervals_is_exact_for_a_geometric_series():
    times = geometric_onsets(0.8)
    assert restitution_from_intervals(times) == pytest.approx(0.8, abs=1e-12)


def test_the_geometric_start_sees_through_an_extra_knock():
    times = series(1.0, 0.2, 0.85, count=15)
    knocked = np.sort(np.concatenate([times, [1.07]]))
    start = geometric_start(knocked)
    assert start.restitution == pytest.approx(0.85, abs=1e-6)
    assert 1 not in start.rows  # the knock is unpaired


def test_pair_is_one_to_one_and_leaves_an_extra_unpaired():
    model = np.array([1.0, 1.2, 1.36, 1.49])
    measured = np.array([1.0005, 1.1, 1.2004, 1.3598, 1.4899])
    rows, cols = pair(measured, model)
    assert rows.tolist() == [0, 2, 3, 4] and cols.tolist() == [0, 1, 2, 3]


CASES = [(0.86, 0.0, 0.25), (0.8, 100.0, 0.5)]


@pytest.mark.parametrize("c, grip, theta0", CASES)
def test_exact_impacts_with_timing_noise_give_the_parameters_back(c, grip, theta0):
    times, _ = exact_stroke(c, grip, theta0, 18)
    rng = np.random.default_rng(7)
    measured = times + 0.6123 + rng.normal(0, 5e-5, len(times))
    fit = fit_onsets(measured, FitSetup(trigger=0.6))
    assert fit.restitution == pytest.approx(c, abs=0.002)
    assert fit.latency == pytest.approx(0.0123, abs=5e-4)
    assert fit.grip[0] == pytest.approx(grip, abs=max(0.05 * grip, 2.5))
    # The uncertainties are honest: the errors are within a few standard deviations.
    u = fit.uncertainties
    assert abs(fit.restitution - c) < 5 * u["restitution"] + 1e-4
    assert abs(fit.grip[0] - grip) < 5 * u["grip"][0] + 0.5
    assert u["omega0"] is None  # fixed


def test_a_known_theta0_pins_the_grip():
    times, _ = exact_stroke(0.85, 120.0, 0.1, 16)
    measured = times + 0.02 + np.random.default_rng(2).normal(0, 5e-5, len(times))
    fit = fit_onsets(measured, FitSetup(theta0=0.1))
    assert fit.grip[0] == pytest.approx(120.0, rel=0.01)
    assert fit.uncertainties["theta0"] is None


def test_missed_and_extra_onsets_do_not_wreck_the_fit():
    times, _ = exact_stroke(0.86, 50.0, 0.3, 20)
    measured = np.delete(times, [6, 13]) + 0.01  # two bounces missed
    measured = np.sort(np.append(measured, times[9] + 0.4 * (times[10] - times[9]) + 0.01))
    fit = fit_onsets(measured, FitSetup(theta0=0.3))
    assert fit.restitution == pytest.approx(0.86, abs=1e-4)
    assert fit.grip[0] == pytest.approx(50.0, rel=0.01)
    assert (~fit.matched).sum() == 1  # the extra
    assert len(fit.missed) == 2
    assert np.allclose(sorted(fit.missed), times[[6, 13]] + 0.01, atol=1e-4)


def test_onsets_that_are_no_bounce_do_not_converge():
    times = np.array([0.1, 0.3, 0.35, 0.8, 0.85, 1.5, 1.52, 1.9])
    with pytest.raises(FitError, match="did not converge: .* rms residual of"):
        fit_onsets(times)


def test_bad_setups_are_refused():
    times = geometric_onsets(0.8, n=8)
    with pytest.raises(ParameterError, match="grip knots"):
        fit_onsets(times, FitSetup(grip_knots=7))
    with pytest.raises(ParameterError, match="theta0 must be above the drumhead"):
        fit_onsets(times, FitSetup(theta0=-1.0))
    with pytest.raises(FitError, match="at least 4 onsets"):
        fit_onsets(times[:3])
    with pytest.raises(FitError, match="increasing"):
        fit_onsets(times[::-1])


def test_a_grip_curve_is_fitted_through_its_knots():
    times, _ = exact_stroke(0.86, 80.0, 0.3, 18)
    fit = fit_onsets(times + 0.01, FitSetup(theta0=0.3, grip_knots=2))
    assert len(fit.grip) == 2 and fit.grip_times[0] == 0.0
    assert all(math.isclose(g, 80.0, rel_tol=0.05) for g in fit.grip)
