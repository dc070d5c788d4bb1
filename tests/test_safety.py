import math

import numpy as np
import pytest
from synthetic import FLOOR, bounce, ramp

from drumc.assemble import Assembly, Segment, assemble
from drumc.controller import Controller
from drumc.errors import ErrorList, SafetyError, Span
from drumc.physics.spec import BounceStroke, SigmoidStroke, StrokeResult
from drumc.program import PlacedNote, Program
from drumc.realize import realize
from drumc.safety import MAX_REPORTED, check, verify
from drumc.stream import MotorStream

HIT = BounceStroke(theta0=0.3, length_samples=1000)
DEFAULT = Controller()


def span(line):
    return Span("t.drum", line, 1)


def compile_(notes, results, controller=DEFAULT, rest_angle=0.3):
    program = Program("t", "t.drum", tuple(notes), (), controller, None, rest_angle)
    return assemble(realize(program, results.__getitem__), program)


def lone(result, line=2, start=1.0, rest_angle=None, **kw):
    spec = SigmoidStroke(length_samples=len(result.angles))
    n = PlacedNote(0, start, "move", spec, span=span(line), **kw)
    first = float(result.angles[0]) if rest_angle is None else rest_angle
    return compile_([n], {spec: result}, rest_angle=first)


def parabola(accel, n=6, rate=1000):
    t = np.arange(n) / rate
    spec = SigmoidStroke(length_samples=n)
    return StrokeResult(0.5 * accel * t * t, np.empty(0), np.empty(0), np.zeros(n), spec, -math.inf)


def test_a_real_bounce_is_safe_although_impacts_kink_the_path():
    a = compile_([PlacedNote(0, 0.0, "hit", HIT)], {HIT: bounce()})
    raw_accel = np.abs(np.diff(a.stream.angles, 2)) * 1e6
    assert raw_accel.max() > Controller().max_accel  # the kinks at the head
    verdict = verify(a)
    assert verdict.ok and verdict.lowest == FLOOR and verdict.peak_accel < 100
    assert "ok: angles -0.2600..0.3000 rad (head -0.2600)" in verdict.summary()


def test_below_the_head_is_reported_at_the_note():
    hit = PlacedNote(0, 0.0, "hit", HIT, span=span(2))
    # Ranged onto -0.3..0.2 rad, the falling ramp starts above the head (where a
    # move can take the stick) and sinks through it and the joint limit.
    dip_spec = SigmoidStroke(start=0.4, end=0.0, length_samples=500)
    dip = PlacedNote(1, 2.0, "dip", dip_spec, range=(-0.3, 0.2), span=span(3))
    a = compile_([hit, dip], {HIT: bounce(), dip_spec: ramp(0.4, 0.0)})
    assert a.stream.angles[2000] == pytest.approx(0.2) and a.stream.angles.min() == -0.3
    errors = check(a).errors
    assert {e.span.line for e in errors} == {3}
    messages = " | ".join(e.message for e in errors)
    assert "below the drumhead at -0.2600 rad" in messages
    assert "below the joint limit min_angle at -0.2623 rad" in messages


def test_above_max_angle():
    (error,) = check(lone(ramp(0.2, 1.5))).errors
    assert error.span.line == 2 and "above the joint limit max_angle 1.2000 rad" in error.message


def test_too_fast():
    errors = check(lone(ramp(0.0, 0.4, n=5))).errors
    speed = [e for e in errors if "moves at" in e.message]
    assert len(speed) == 1 and speed[0].span.line == 2
    assert "moves at 100.0 rad/s" in speed[0].message and "max_speed 60 rad/s" in speed[0].message
    # Reaching 100 rad/s within one sample is also a violation of max_accel.
    assert any("accelerates at 100000 rad/s²" in e.message for e in errors)


def test_too_much_acceleration_but_not_too_fast():
    (error,) = check(lone(parabola(8000.0))).errors
    assert "accelerates at 8000 rad/s²" in error.message and error.span.line == 2


def test_jump_between_pieces():
    angles = np.concatenate([np.zeros(10), np.full(10, 0.5)])
    segments = (Segment(0, 10, "note", "a", span(2), 0), Segment(10, 20, "note", "b", span(3), 1))
    stream = MotorStream("t", angles, (), (), Controller())
    (error,) = check(Assembly(stream, segments, FLOOR)).errors
    assert error.span.line == 3 and "jumps by 0.5000 rad" in error.message


def test_all_violations_collected_and_raised_together():
    fast, steep = ramp(0.0, 0.4, n=5), parabola(8000.0)
    specs = [SigmoidStroke(length_samples=5, end=0.4), SigmoidStroke(length_samples=6, end=0.1)]
    notes = [
        PlacedNote(0, 1.0, "fast", specs[0], span=span(4)),
        PlacedNote(1, 3.0, "steep", specs[1], span=span(7)),
    ]
    a = compile_(notes, dict(zip(specs, (fast, steep), strict=True)), rest_angle=0.0)
    with pytest.raises(ErrorList) as info:
        verify(a)
    assert all(isinstance(e, SafetyError) for e in info.value.errors)
    lines = sorted((e.span.line, e.message.split(" at ")[0]) for e in info.value.errors)
    assert lines == [(4, "'fast' accelerates"), (4, "'fast' moves"), (7, "'steep' accelerates")]


def test_many_violations_are_listed_in_line_order_and_capped():
    up, down = SigmoidStroke(length_samples=5, end=0.4), SigmoidStroke(length_samples=5, start=0.4)
    specs = [up if i % 2 == 0 else down for i in range(150)]
    notes = [PlacedNote(i, 1.0 + i, "fast", s, span=span(300 - i)) for i, s in enumerate(specs)]
    results = {up: ramp(0.0, 0.4, n=5), down: ramp(0.4, 0.0, n=5)}
    # Each note starts where the one before left the stick (no move could arrive at
    # 100 rad/s), then jumps to 100 rad/s: one speed and one acceleration error each.
    errors = check(compile_(notes, results, rest_angle=0.0)).errors
    assert len(errors) == MAX_REPORTED + 1
    lines = [e.span.line for e in errors[:-1]]
    assert lines == sorted(lines) and lines[0] == 151
    assert errors[-1].message == "... and 200 more safety violations not shown"
