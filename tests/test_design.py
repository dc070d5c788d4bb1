"""`drumc design` and the library's ornaments: strokes solved from target onsets and speeds."""

import json
import math

import numpy as np
import pytest
from cli_run import drumc

from drumc import frontend, library
from drumc.compiler import compile_program_full
from drumc.errors import DrumcError
from drumc.fit.design import DesignError, DesignSetup, Target, design
from drumc.fit.design_report import stroke_line
from drumc.frontend import program_from_text
from drumc.physics.stick import MINIBALL, SNARE, STANDARD_GRAVITY

C = SNARE.restitution
ALPHA, BETA = MINIBALL.gains

# The targets each shipped ornament was designed for (orchestra/rdp.orc), written out
# by hand: (time s, speed rad/s or None), and the hit a note lands on.
ORNAMENTS = {
    "flam": ([(0.03, 1.2), (0.055, 4.6)], 2),
    "drag": ([(0.03, 1.2), (0.06, 1.2), (0.085, 4.6)], 3),
    "double": ([(0.1, 4.0), (0.18, 4.0)], 1),
    "buzz": ([(0.075, 3.0)] + [(0.075 + 0.02 * k, None) for k in range(1, 8)], 1),
}


def _targets(pairs):
    return [Target(t, v) for t, v in pairs]


@pytest.mark.parametrize("name", ORNAMENTS)
def test_each_shipped_ornament_hits_its_targets_within_1_ms_and_2_percent(name):
    pairs, main = ORNAMENTS[name]
    spec = frontend.rdp_strokes()[name]
    result = library.simulate(spec)
    assert spec.main_hit == main
    assert len(result.impact_times) == len(pairs)  # no extra impact before the restore
    for (t, v), hit_t, hit_v in zip(pairs, result.impact_times, result.impact_speeds, strict=True):
        assert abs(hit_t - t) <= 1e-3
        if v is not None:
            assert abs(hit_v / v - 1) <= 0.02
    # And far better than the tolerance: the written stroke is the solver's to ~10 ns.
    assert np.max(np.abs(result.impact_times - [t for t, _ in pairs])) < 1e-6


@pytest.mark.parametrize("name", ORNAMENTS)
def test_designing_the_ornament_again_reproduces_the_shipped_stroke(name):
    pairs, main = ORNAMENTS[name]
    d = design(_targets(pairs), DesignSetup(main_hit=main))
    shipped = frontend.rdp_strokes()[name]
    assert d.spec.theta0 == pytest.approx(shipped.theta0, abs=1e-9)
    assert d.spec.length_samples == shipped.length_samples
    assert d.spec.restore == shipped.restore
    assert np.array(d.spec.grip.points) == pytest.approx(np.array(shipped.grip.points), abs=1e-4)
    assert d.spec.grip.shapes == shipped.grip.shapes


def _accel(grip: float) -> float:
    return ALPHA * STANDARD_GRAVITY + BETA * grip


def test_a_louder_hit_pulls_harder_on_the_way_down_by_the_energy_integral():
    # Up at A_r, down at A_f from the top: v = u·sqrt(A_f / A_r), u = c·v_before (Eq. 17).
    d = design(_targets([(0.03, 1.2), (0.06, 4.0)]))
    (_, _), (_, rise), (_, fall), _ = d.spec.grip.points
    v1, v2 = d.result.impact_speeds[:2]
    assert v2 == pytest.approx(C * v1 * math.sqrt(_accel(fall) / _accel(rise)), rel=1e-6)
    assert fall > rise  # louder than the rebound: the grip pulls harder on the way down


def test_a_free_speed_flight_has_one_grip_and_comes_back_at_the_rebound_speed():
    d = design(_targets([(0.08, 3.0), (0.1, None), (0.115, None)]))
    speeds = d.result.impact_speeds
    assert speeds[1] == pytest.approx(C * speeds[0], rel=1e-7)
    assert speeds[2] == pytest.approx(C * speeds[1], rel=1e-7)
    assert len(d.spec.grip.points) == 4  # the drop, one level per flight, off after the last


def test_a_drop_from_rest_without_a_speed_is_gravity_alone():
    # Under gravity alone from rest, v1² = 2αg(sin θ0 − sin θ_max) (Eq. 15's energy integral).
    d = design(_targets([(0.1, None)]))
    assert d.spec.grip.points[0][1] == 0.0
    floor = SNARE.theta_max(MINIBALL)
    v = math.sqrt(2 * _accel(0) * (math.sin(d.spec.theta0) - math.sin(floor)))
    assert d.result.impact_speeds[0] == pytest.approx(v, rel=1e-7)
    assert d.result.impact_times[0] == pytest.approx(0.1, abs=1e-9)


def test_a_flam_tighter_than_the_physics_allows_names_the_reachable_range():
    with pytest.raises(DesignError) as info:
        design(_targets([(0.03, 1.2), (0.033, 4.6)]))
    message = info.value.message
    assert "tighter than the physics allows" in message
    lo, hi = (float(x) for x in _range_ms(message))
    # The named range is the true one: just inside it designs, just outside it does not.
    design(_targets([(0.03, 1.2), (0.03 + (lo + 0.05) / 1e3, 4.6)]))
    design(_targets([(0.03, 1.2), (0.03 + (hi - 0.05) / 1e3, 4.6)]))
    with pytest.raises(DesignError):
        design(_targets([(0.03, 1.2), (0.03 + (hi + 0.1) / 1e3, 4.6)]))
    assert 3 < lo < 10  # 10 ms flams are playable (within the controller's max_accel)


def _range_ms(message: str) -> tuple[str, str]:
    words = message.split("can come ")[1].split()
    return words[0], words[3]


def test_a_tight_10_ms_flam_plays_safely_in_a_score(tmp_path):
    d = design(_targets([(0.03, 1.2), (0.04, 4.6)]), DesignSetup(main_hit=2))
    (tmp_path / "tight.orc").write_text('include "rdp"\n' + stroke_line(d, "tight") + "\n")
    score = tmp_path / "s.drum"
    score.write_text('orchestra "tight"\nanchor impact\ni 1s tight\ni 2s tight\n')
    out = drumc("check", score)
    assert out.returncode == 0, out.stderr
    assert "safety ok" in out.stdout


def test_ornament_notes_land_on_their_main_hit():
    text = "anchor impact\ni 1s flam\ni 2s drag\ni 3s double\ni 4s buzz\ni 5s flam reverse\n"
    stream = compile_program_full(program_from_text(text, "t.drum")).stream
    hits: dict[int, list[float]] = {}
    for onset in sorted(stream.onsets, key=lambda o: o.time):
        hits.setdefault(onset.note, []).append(onset.time)
    assert hits[0][1] == pytest.approx(1.0, abs=1e-6)  # the flam's main hit, its second
    assert hits[0][0] == pytest.approx(1.0 - 0.025, abs=1e-6)  # the grace 25 ms before
    assert hits[1][2] == pytest.approx(2.0, abs=1e-6)
    assert hits[2][0] == pytest.approx(3.0, abs=1e-6)
    assert hits[3][0] == pytest.approx(4.0, abs=1e-6)
    assert hits[4][1] == pytest.approx(5.0, abs=1e-6)  # counted as played when reversed


def test_main_hit_must_be_a_whole_number_at_least_one():
    with pytest.raises(DrumcError) as info:
        compile_program_full(program_from_text("i 1s flam main_hit=0\n", "t.drum"))
    assert "main_hit" in str(info.value.format())


def test_cli_writes_a_stroke_that_parses_and_hits_the_targets(tmp_path):
    orc, png = tmp_path / "f.orc", tmp_path / "f.png"
    out = drumc(
        "design",
        "--onsets",
        "0.2,0.23",
        "--speeds",
        "1.5,4.0",
        "--name",
        "flam2",
        "--main-hit",
        "2",
        "-o",
        orc,
        "--plot",
        png,
    )
    assert out.returncode == 0, out.stderr
    assert png.stat().st_size > 1000
    spec = frontend.load_orchestra(orc).strokes["flam2"]
    result = library.simulate(spec)
    assert result.impact_times[:2] == pytest.approx([0.2, 0.23], abs=1e-6)
    assert result.impact_speeds[:2] == pytest.approx([1.5, 4.0], rel=1e-5)
    assert spec.main_hit == 2


def test_cli_json_and_a_targets_file(tmp_path):
    targets = tmp_path / "t.csv"
    targets.write_text("time_s,speed_rad_s\n0.1,4\n0.18,\n")
    out = drumc("design", "--targets", targets, "--json")
    assert out.returncode == 0, out.stderr
    payload = json.loads(out.stdout)
    assert [h["target_speed_rad_s"] for h in payload["hits"]] == [4.0, None]
    assert payload["hits"][1]["speed_rad_s"] == pytest.approx(C * 4.0, rel=1e-6)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--onsets", "0.03,0.033", "--speeds", "1.2,4.6"], "tighter than the physics allows"),
        (["--onsets", "0.03,0.06", "--speeds", "1.2"], "one per onset"),
        (["--onsets", "0.06,0.03"], "increase strictly"),
        (["--onsets", "0.03,abc"], "expected a number"),
        (["--onsets", "0.1,0.2", "--main-hit", "3"], "main hit"),
        (["--onsets", "0.1", "--speeds", "99"], "[0.001, 60]"),
    ],
)
def test_cli_bad_targets_are_one_error_and_nothing_is_written(tmp_path, args, needle):
    orc = tmp_path / "x.orc"
    out = drumc("design", *args, "-o", orc)
    assert out.returncode == 2
    assert needle in out.stderr and "Traceback" not in out.stderr
    assert not orc.exists()


def test_a_long_sustained_buzz_makes_every_hit_even_where_a_hit_meets_a_grip_step():
    # 40 hits at 3 rad/s every 10 ms: each grip step sits within ~1e-14 s of an impact,
    # where the engine once took a second, phantom impact (a rising stick "landing").
    d = design(_targets([(0.075 + 0.01 * k, 3.0) for k in range(40)]))
    assert len(d.result.impact_times) == 40
    assert np.diff(d.result.impact_times) == pytest.approx(0.01, abs=1e-9)
