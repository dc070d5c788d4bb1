"""The nonlinear loop: the drumhead as a contact, torque saturation, misses, feedforward,
the gain schedule and lead compensation, each against a truth worked out independently."""

import math
from dataclasses import replace

import numpy as np
import pytest

from drumc.compiler import compile_file_full
from drumc.controller import Controller
from drumc.physics.stick import MINIBALL, SNARE, STANDARD_GRAVITY
from drumc.preview import (
    Gains,
    GainTable,
    arm_for,
    default_plant,
    feedforward_torque,
    gain_schedule,
    lead_reference,
    preview,
    simulate,
)
from drumc.preview.schedule import owners
from drumc.stream import Marker, MotorStream, Onset

HEAD = SNARE.theta_max(MINIBALL)


@pytest.fixture(scope="module")
def alive():
    return compile_file_full("scores/alive.drum")


@pytest.fixture(scope="module")
def plant():
    return default_plant()


def test_the_tracked_stick_never_goes_below_the_head(alive, plant):
    run = preview(alive, plant)
    assert np.min(run.trace.angle) >= alive.stream.head
    assert len(run.trace.impact_times) > 400  # and it does strike it, often


def test_a_dropped_stick_rebounds_with_the_heads_restitution(plant):
    # The motor off (a vanishing gain, no friction, no damping): the stick falls from
    # level under gravity.  Energy gives the first impact speed, and a flight under
    # gravity alone returns at the speed it left: the second impact is c times the first.
    free = replace(plant, kp=1e-9, ki=0.0, kd=0.0, viscous=0.0, coulomb_friction=False,
                   quantization=False, rate=10_000.0, delay=0.0)  # fmt: skip
    arm = arm_for(free, MINIBALL, HEAD, 0.86)
    trace = simulate(np.zeros(10_000), free, arm)
    drop = math.sqrt(2 * arm.gravity_torque * -math.sin(HEAD) / arm.inertia)
    assert trace.impact_speeds[0] == pytest.approx(drop, rel=2e-3)
    assert trace.impact_speeds[1] == pytest.approx(0.86 * trace.impact_speeds[0], rel=2e-3)
    assert np.min(trace.angle) >= HEAD


def test_a_step_beyond_the_torque_limit_saturates(plant):
    plant = replace(plant, viscous=0.0, coulomb_friction=False)
    arm = arm_for(plant, MINIBALL, -math.inf, 1.0)
    step = np.full(1000, 0.5)  # kp·0.5 rad = 4 N·m, the stick gets 0.513
    step[0] = 0.0
    trace = simulate(step, plant, arm)
    assert trace.saturated[1:20].all()  # from the first tick that sees the step
    assert np.max(np.abs(trace.torque)) <= plant.stick_torque_limit + 1e-12
    # Saturated and without friction, the stick accelerates at most (limit + gravity) / J.
    top = (plant.stick_torque_limit + arm.gravity_torque) / arm.inertia
    assert np.max(np.abs(np.diff(trace.velocity))) * plant.rate <= top * (1 + 1e-9)


def test_a_gentle_motion_never_saturates(plant):
    arm = arm_for(plant, MINIBALL, HEAD, 0.86)
    t = np.arange(3000) / plant.rate
    wave = 0.05 * np.sin(2 * math.pi * t)
    trace = simulate(wave, plant, arm)
    assert not trace.saturated.any()
    assert np.max(np.abs(trace.torque)) < 0.2 * plant.stick_torque_limit


SCORE = 'orchestra "rdp"\nhome 0rad\ni 0.5s gravity_f\n'


@pytest.fixture(scope="module")
def drop(tmp_path_factory):
    path = tmp_path_factory.mktemp("score") / "drop.drum"
    path.write_text(SCORE, encoding="utf-8")
    return compile_file_full(path)


def test_a_motor_too_weak_to_lift_the_stick_misses_the_note(drop, plant):
    weak = replace(plant, torque_limit=1e-3)  # 2.7 mN·m at the stick, gravity pulls 27
    note = preview(drop, weak).notes[0]
    assert note.hit is False and note.lag_ms is None and note.speed_ratio is None
    strong = preview(drop, plant).notes[0]
    assert strong.hit is True and abs(strong.lag_ms) < 5


def test_feedforward_reduces_the_first_impact_lag_on_alive(alive, plant):
    without = preview(alive, plant).summary
    with_ff = preview(alive, replace(plant, feedforward=True)).summary
    assert with_ff["first_hit_lag_rms_ms"] < 0.5 * without["first_hit_lag_rms_ms"]
    assert with_ff["tracking_rms_rad"] < without["tracking_rms_rad"]


def tiny_stream(angles, onsets=(), markers=(), rate=1000):
    return MotorStream("tiny", np.asarray(angles, dtype=float), tuple(onsets), tuple(markers),
                       Controller(rate=rate), head=HEAD)  # fmt: skip


def test_feedforward_torque_is_inertia_plus_gravity_away_from_impacts(plant):
    rate = 1000
    t = np.arange(2000) / rate
    angles = 0.1 * t**2  # α = 0.2 rad/s² everywhere
    quiet = replace(plant, viscous=0.0, coulomb_friction=False)
    torque = feedforward_torque(tiny_stream(angles), quiet)
    arm = arm_for(quiet, MINIBALL, HEAD, 1.0)
    middle = (angles[:-1] + angles[1:]) / 2
    expected = arm.inertia * 0.2 + MINIBALL.mass * STANDARD_GRAVITY * MINIBALL.com * np.cos(middle)
    assert np.allclose(torque[1:-3], expected[1:-2], rtol=1e-9, atol=1e-12)


def test_feedforward_bridges_the_kink_of_an_impact(plant):
    rate = 1000
    t = np.arange(200) / rate
    impact = 0.1005
    v = np.where(t < impact, -2.0 * (t - impact), 1.72 * (t - impact))  # a V on the head
    stream = tiny_stream(HEAD + np.abs(v), [Onset(impact, 2.0, 0, "x")])
    torque = feedforward_torque(stream, replace(plant, coulomb_friction=False, viscous=0.0))
    arm = arm_for(plant, MINIBALL, HEAD, 1.0)
    # The kink would ask for (2 + 1.72) rad/s in one tick: 3720 rad/s² of motor torque.
    # (The two ends, where the stream starts and stops moving, are not impacts.)
    assert np.max(np.abs(torque[2:-3])) < arm.gravity_torque * 1.01


def test_gain_schedule_follows_each_notes_markers():
    markers = [Marker(0.1, "prep single", "prep", 0), Marker(0.2, "single", "note", 0),
               Marker(0.5, "rest", "rest", None), Marker(0.7, "roll", "note", 1)]  # fmt: skip
    stream = tiny_stream(np.zeros(1000), markers=markers)
    table = GainTable(Gains(1.0, 2.0, 3.0), {"single": Gains(10.0, 20.0, 30.0)})
    schedule = gain_schedule(stream, table)
    assert schedule.shape == (1000, 3)
    assert (schedule[:100] == [1, 2, 3]).all()  # before the first marker
    assert (schedule[100:500] == [10, 20, 30]).all()  # the preparation and the note
    assert (schedule[500:] == [1, 2, 3]).all()  # the rest, and a stroke not in the table
    assert list(owners(stream)[[50, 150, 450, 600, 900]]) == [-1, 0, 0, -1, 1]


def test_per_stroke_gains_are_what_the_loop_uses(alive, plant):
    table = GainTable(Gains(plant.kp, plant.ki, plant.kd), {"single": Gains(20.0, 100.0, 0.2)})
    run = preview(alive, plant, table)
    singles = [n for n in run.notes if n.stroke == "single"]
    plain = {n.note: n for n in preview(alive, plant).notes}
    assert any(n.lag_ms != plain[n.note].lag_ms for n in singles)
    others = [n for n in run.notes if n.stroke != "single" and n.note < singles[0].note]
    assert all(n.lag_ms == plain[n.note].lag_ms for n in others)


def test_lead_moves_each_note_earlier_by_its_lag():
    angles = np.concatenate([np.zeros(100), np.linspace(0, 1, 50), np.ones(50), np.zeros(100)])
    markers = [Marker(0.1, "a", "note", 0), Marker(0.2, "rest", "rest", None)]
    stream = tiny_stream(angles, markers=markers)
    shifted = lead_reference(stream, {0: 0.010})  # 10 ticks early
    assert np.allclose(shifted[90:190], angles[100:200])
    assert np.all(shifted[190:200] == angles[199])  # the freed ticks hold the last angle
    assert np.array_equal(shifted[200:], angles[200:])  # the rest is not shifted


def test_lead_compensation_puts_first_impacts_on_the_written_time(alive, plant):
    ff = replace(plant, feedforward=True)
    assert (
        preview(alive, ff, lead=True).summary["first_hit_lag_rms_ms"]
        < 0.5 * (preview(alive, ff).summary["first_hit_lag_rms_ms"])
    )
