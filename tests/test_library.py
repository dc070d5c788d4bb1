"""The default RDP stroke library (thesis 5.2.1) and cached simulation."""

import math
import subprocess
import sys

import numpy as np
import pytest

from drumc import frontend, library
from drumc.errors import ParameterError
from drumc.physics.engine import simulate as simulate_uncached
from drumc.physics.profiles import Constant, Curve, Pulse
from drumc.physics.spec import BounceStroke, Restore, SigmoidStroke
from drumc.physics.stick import MINIBALL, SNARE, STANDARD_GRAVITY

LEVELS = ("pp", "p", "mp", "mf", "f")

# The library as the thesis and docs/physics.md describe it, written out by
# hand: orchestra/rdp.orc must resolve to exactly these specs.
LEVEL_THETA0 = {"pp": -0.20, "p": -0.10, "mp": 0.05, "mf": 0.25, "f": 0.50}
# s: where each level's grip changes: later for a louder level, whose bounces last longer.
LEVEL_CHANGE = {"pp": 0.2, "p": 0.3, "mp": 0.4, "mf": 0.5, "f": 0.6}


def _low_to_high(t: float) -> Curve:
    points = ((0.0, 10.0), (t, 10.0), (t + 0.1, 150.0), (t + 0.5, 150.0), (t + 0.6, 20.0))
    return Curve(tuple((round(a, 9), b) for a, b in points))


def _high_to_low(t: float) -> Curve:
    return Curve(((0.0, 150.0), (t, 150.0), (round(t + 0.05, 9), 0.0)))


FAMILIES = {
    "gravity": lambda t: Constant(0.0),
    "l2h": _low_to_high,
    "h2l": _high_to_low,
}
ORNAMENTS = ("flam", "drag", "double", "buzz")  # designed: tests/test_design.py
EXPECTED = {
    "single": BounceStroke(
        theta0=0.0, length_samples=454, restore=Restore(target=0.0, duration=0.3, after_impacts=1)
    ),
    "prep": SigmoidStroke(start=SNARE.theta_max(MINIBALL), end=0.0, length_samples=5000),
    **{
        f"{family}_{level}": BounceStroke(
            theta0=LEVEL_THETA0[level], grip=grip(LEVEL_CHANGE[level])
        )
        for family, grip in FAMILIES.items()
        for level in LEVELS
    },
    "constant": BounceStroke(theta0=0.0, grip=Constant(100.0)),
    "pulse": BounceStroke(theta0=0.0, grip=Pulse(period=0.4, duty=0.05, amplitude=189.0)),
}


def test_the_shipped_orchestra_is_the_documented_library():
    strokes = frontend.rdp_strokes()
    assert list(strokes) == list(EXPECTED) + list(ORNAMENTS)
    for name, spec in EXPECTED.items():
        assert strokes[name] == spec, name


def test_library_names_and_lengths():
    names = (
        ["single", "prep"]
        + [f"{fam}_{lv}" for fam in ("gravity", "l2h", "h2l") for lv in LEVELS]
        + ["constant", "pulse"]
    )
    assert len(names) == 19  # the thesis's 17, constant and pulse
    assert list(frontend.rdp_strokes()) == names + list(ORNAMENTS)
    lengths = {name: spec.length_samples for name, spec in frontend.rdp_strokes().items()}
    assert lengths.pop("single") == 454
    for name in ORNAMENTS:
        assert lengths.pop(name) < 1000  # an ornament is a short stroke
    assert set(lengths.values()) == {5000}
    assert isinstance(frontend.rdp_strokes()["prep"], SigmoidStroke)


@pytest.fixture(scope="module")
def results():
    return dict(
        zip(
            frontend.rdp_strokes(),
            library.simulate_many(frontend.rdp_strokes().values()),
            strict=True,
        )
    )


def test_every_library_stroke_is_safe_and_restored(results):
    for name, result in results.items():
        spec = result.spec
        assert np.all(np.isfinite(result.angles)), name
        assert np.all(result.angles >= result.floor), name
        assert np.max(np.abs(np.diff(result.angles))) < 0.02, name  # < 20 rad/s per sample
        if isinstance(spec, BounceStroke):
            assert result.angles[0] == spec.theta0, name
            assert result.angles[-1] == 0.0, name
            assert result.impact_times.size >= 1, name


def test_single_hits_once(results):
    single = results["single"]
    assert single.impact_times.size == 1
    # Restored from its one rebound, once that has slowed enough to rise to level
    # without passing it.
    assert single.info["restore_requested"] == single.impact_times[0]
    tail = single.angles[int(single.info["restore_start"] * 1000) :]
    assert np.all(np.diff(tail) >= 0) and tail.max() == 0.0


def test_dynamic_levels_order_the_first_impact_speed(results):
    alpha = MINIBALL.gains[0]
    for family in ("gravity", "l2h", "h2l"):
        speeds = [results[f"{family}_{lv}"].impact_speeds[0] for lv in LEVELS]
        assert speeds == sorted(speeds) and len(set(speeds)) == 5, family
    floor = results["gravity_pp"].floor
    for lv in LEVELS:
        # A drop from rest under gravity alone: v² = 2 α g (sin θ0 − sin θ_max).
        drop = 2 * alpha * STANDARD_GRAVITY * (math.sin(LEVEL_THETA0[lv]) - math.sin(floor))
        assert results[f"gravity_{lv}"].impact_speeds[0] == pytest.approx(math.sqrt(drop), rel=1e-8)


def test_grip_shapes_change_the_bounce_rate(results):
    def count(name, lo, hi):
        t = results[name].impact_times
        return np.count_nonzero((t > lo) & (t < hi))

    # The firm squeeze from 0.5 s to 0.9 s packs the bounces closer than gravity alone
    # (pp is left out: its free bounce has died into a buzz by then anyway).
    for lv in LEVELS[1:]:
        assert count(f"l2h_{lv}", 0.5, 1.0) >= 1.5 * count(f"gravity_{lv}", 0.5, 1.0), lv
    # The squeeze at the start makes the first bounces quicker than gravity alone.
    for lv in LEVELS:
        first = np.diff(results[f"h2l_{lv}"].impact_times[:3])
        assert np.all(first < 0.7 * np.diff(results[f"gravity_{lv}"].impact_times[:3])), lv


def test_constant_grip_compresses_the_free_bounce_in_time(results):
    constant = results["constant"]
    free = simulate_uncached(BounceStroke(theta0=0.0, grip=Constant(0.0)))
    alpha, beta = MINIBALL.gains
    scale = math.sqrt(alpha * STANDARD_GRAVITY / (alpha * STANDARD_GRAVITY + beta * 100.0))
    n = min(len(constant.impact_times), len(free.impact_times)) - 1
    np.testing.assert_allclose(constant.impact_times[:n], free.impact_times[:n] * scale, rtol=1e-7)


def test_pulses_sustain_the_bounce(results):
    pulse = results["pulse"]
    assert pulse.info["restore"] != "rest"
    late = pulse.impact_times[(pulse.impact_times > 3.0)]
    assert late.size >= 3
    # 5 % of 0.4 s: on for the first 20 ms of each period (the edge sample rounds either way).
    np.testing.assert_array_equal(pulse.grip[:20], 189.0)
    assert pulse.grip[21:400].max() == 0.0


def test_simulate_many_keeps_order_and_simulates_each_spec_once():
    a, b = frontend.rdp_strokes()["single"], frontend.rdp_strokes()["prep"]
    out = library.simulate_many([a, b, a])
    assert [r.spec for r in out] == [a, b, a]
    assert out[0] is out[2]


def test_unknown_stroke_name_suggests_close_ones():
    with pytest.raises(ParameterError) as info:
        frontend.stroke("gravty_f")
    assert "gravity_f" in info.value.format()
    assert frontend.stroke("pulse") is frontend.rdp_strokes()["pulse"]


def test_simulation_does_not_load_the_parser():
    # The back end (cached simulation, realize) stands without the language front end.
    code = (
        "import sys, drumc.library, drumc.realize, drumc.stream; "
        "print(sorted(m for m in sys.modules if m in ('lark', 'drumc.lang.resolve',"
        " 'drumc.lang.parser', 'drumc.frontend')))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


@pytest.mark.parametrize("family", ["l2h", "h2l"])
@pytest.mark.parametrize("level", LEVELS)
def test_every_level_changes_its_grip_while_the_stick_still_bounces(results, family, level):
    # Fig. 26 (the squeeze packs the bounces) and Fig. 27 (the release lets them fly
    # longer) at every level: impacts before the change and after it is complete.
    times = results[f"{family}_{level}"].impact_times
    change = LEVEL_CHANGE[level]
    done = change + (0.1 if family == "l2h" else 0.05)
    assert np.sum(times < change) >= 2
    assert np.sum(times > done) >= 5
    flights = np.diff(times)
    c = SNARE.restitution
    k = int(np.searchsorted(times, change))  # the flight the change begins in is flights[k-1]
    across = flights[k] / flights[k - 2]  # the flight after it vs the one before it
    if family == "l2h":
        assert across < c * c * 0.9  # packed closer than two free bounces (c² apart)
    else:
        assert across > 1.0  # the free flight after the release is longer, not c times shorter
