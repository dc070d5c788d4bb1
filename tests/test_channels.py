"""Feedforward and scheduling channels against hand-built streams whose derivatives are known."""

import io

import numpy as np
import pytest

from drumc.compiler import compile_file_full
from drumc.controller import Controller
from drumc.render import channels as chm
from drumc.render import controller as ctl
from drumc.stream import Marker, MotorStream, Onset

RATE = 1000
H = 1 / RATE


def _stream(angles, onsets=(), markers=(), grip=None):
    angles = np.asarray(angles, dtype=float)
    return MotorStream("piece", angles, tuple(onsets), tuple(markers), Controller(), grip=grip)


def _csv(stream) -> np.ndarray:
    buffer = io.BytesIO()
    ctl.write_csv(stream, buffer)
    return np.loadtxt(io.BytesIO(buffer.getvalue()), delimiter=",", skiprows=1)


def v_shape(tau=0.0104, down=-4.0, up=3.0, n=30):
    """The stick falls at ``down`` rad/s onto the head at ``tau`` s and leaves at ``up``."""
    t = np.arange(n) / RATE
    angles = np.where(t < tau, down * (t - tau), up * (t - tau))
    return _stream(angles, [Onset(tau, -down, 0, "single")])


def test_csv_velocity_at_an_impact_is_the_one_sided_difference():
    # Impact at 10.4 ms, between samples 10 and 11. Central differences (np.gradient,
    # the old velocity) read (a[11] − a[9]) / 2h there: neither −4 nor +3.
    stream = v_shape()
    a = stream.angles
    data = _csv(stream)
    assert data[10, 2] == pytest.approx((3 * a[10] - 4 * a[9] + a[8]) / (2 * H), abs=1e-6)
    assert data[11, 2] == pytest.approx((-3 * a[11] + 4 * a[12] - a[13]) / (2 * H), abs=1e-6)
    # Each side is a straight line, so every one-sided difference is exact.
    np.testing.assert_allclose(data[:11, 2], -4.0, atol=1e-6)
    np.testing.assert_allclose(data[11:, 2], 3.0, atol=1e-6)
    np.testing.assert_allclose(data[:, 4], 0.0, atol=1e-3)  # accel: no kink differenced
    central = np.gradient(a, H)
    assert abs(central[10] - data[10, 2]) > 1 and abs(central[11] - data[11, 2]) > 1


def arcs(impacts, v_up, alpha, n):
    """Bounces under constant acceleration ``alpha``: after each impact the stick leaves
    the head (angle 0) at ``v_up`` rad/s.  Returns angles, exact velocity and accel."""
    t = np.arange(n) / RATE
    last = np.searchsorted(impacts, t, side="right") - 1  # the impact each sample follows
    s = t - np.asarray(impacts)[last]
    return v_up * s + alpha * s * s / 2, v_up + alpha * s, np.full(n, alpha)


def test_parabolic_bounces_give_exact_velocity_and_acceleration():
    # 3-point differences are exact for parabolas, central or one-sided, so within each
    # flight the channels equal the analytic derivatives; impacts at non-sample times.
    impacts = [0.0, 0.0303, 0.0556]
    angles, v, acc = arcs(impacts, 6.0, -400.0, 80)
    hits = chm.impact_samples(impacts, 80, RATE)
    np.testing.assert_array_equal(hits, [0, 31, 56])
    np.testing.assert_allclose(chm.velocity(angles, RATE, hits), v, atol=1e-9)
    np.testing.assert_allclose(chm.acceleration(angles, RATE, hits), acc, atol=1e-6)


def test_short_pieces_never_difference_across_an_impact():
    # Impacts at 10.5, 11.5 and 13.5 ms: sample 11 is alone between two impacts (velocity
    # 0, accel 0); samples 12, 13 form a piece of two (2-point velocity, accel 0).
    impacts = [0.0, 0.0105, 0.0115, 0.0135]
    angles, _, _ = arcs(impacts, 0.5, -300.0, 30)
    hits = chm.impact_samples(impacts, 30, RATE)
    vel = chm.velocity(angles, RATE, hits)
    acc = chm.acceleration(angles, RATE, hits)
    assert vel[11] == 0.0 and acc[11] == 0.0
    assert vel[12] == vel[13] == pytest.approx((angles[13] - angles[12]) / H)
    assert acc[12] == acc[13] == 0.0
    assert vel[10] == pytest.approx((3 * angles[10] - 4 * angles[9] + angles[8]) / (2 * H))


def test_impact_flag_is_the_first_sample_at_or_after_each_impact():
    n = 20
    onsets = [Onset(t, 1.0, 0, "single") for t in (0.0, 0.0031, 0.005, 0.0091, 0.0093, 0.5)]
    flags = chm.channels(_stream(np.zeros(n), onsets)).impact
    # 0 → sample 0; 3.1 ms → 4; exactly 5 ms → 5; 9.1 and 9.3 ms share sample 10;
    # 0.5 s is past the end of the stream and flags nothing.
    assert np.flatnonzero(flags).tolist() == [0, 4, 5, 10]
    assert flags.dtype == np.int8 and set(flags.tolist()) <= {0, 1}


def test_an_impact_on_a_sample_belongs_to_the_side_after_it():
    stream = v_shape(tau=0.010)  # the head is reached exactly at sample 10
    vel = chm.channels(stream).velocity
    assert vel[9] == pytest.approx(-4.0) and vel[10] == pytest.approx(3.0)


def test_note_ids_follow_the_markers():
    markers = (
        Marker(0.003, "single", "note", 0),
        Marker(0.006, "prep rest", "prep"),  # a preparation into a rest: no note
        Marker(0.006, "rest", "rest"),
        Marker(0.010, "prep gravity_f", "prep", 1),  # prepares note 1
        Marker(0.012, "gravity_f", "note", 1),
        Marker(0.016, "single", "note", 2),
    )
    ids = chm.channels(_stream(np.zeros(20), markers=markers)).note
    expected = [-1] * 3 + [0] * 3 + [-1] * 4 + [1] * 6 + [2] * 4
    assert ids.tolist() == expected


def test_grip_is_the_stream_grip_or_zeros():
    assert chm.channels(_stream(np.zeros(5))).grip.tolist() == [0.0] * 5
    grip = np.array([0.0, 10.0, 150.0, 189.0, 0.0])
    data = _csv(_stream(np.zeros(5), grip=grip))
    np.testing.assert_array_equal(data[:, 7], grip)


def test_alive_channels_are_consistent_with_its_onsets_and_markers():
    c = compile_file_full("scores/alive.drum")
    stream = c.stream
    ch = chm.channels(stream)
    hits = chm.impact_samples([o.time for o in stream.onsets], len(stream.angles), stream.rate)
    # Every impact is inside the samples of the note that played it.
    assert ch.note[hits].tolist() == [o.note for o in stream.onsets]
    assert ch.impact.sum() == len(set(hits.tolist()))
    # At a fast impact the masked velocity reads the arrival speed, not ≈ 0.
    fastest = max(range(len(stream.onsets)), key=lambda k: stream.onsets[k].speed)
    before = hits[fastest] - 1
    assert ch.velocity[before] == pytest.approx(-stream.onsets[fastest].speed, rel=0.05)
    assert ch.velocity[hits[fastest]] > 0
    # Away from impacts the channels are the plain central differences.
    far = np.ones(len(stream.angles), dtype=bool)
    for d in (-2, -1, 0, 1):
        far[np.clip(hits + d, 0, len(far) - 1)] = False
    far[[0, -1]] = False
    np.testing.assert_allclose(ch.velocity[far], np.gradient(stream.angles, 1e-3)[far], atol=1e-9)
    assert np.abs(ch.accel).max() <= stream.controller.max_accel


def test_impact_samples_is_searchsorted_on_the_sample_times():
    from drumc.render.channels import impact_samples

    rng = np.random.default_rng(4)
    for rate, n in ((1000, 5000), (977, 3001), (44100, 20000)):
        sample_times = np.arange(n) / rate
        on_samples = sample_times[rng.integers(0, n, 200)]  # exactly on a sample
        times = np.concatenate(
            [
                rng.uniform(-1, n / rate + 1, 500),
                on_samples,
                np.nextafter(on_samples, -np.inf),
                np.nextafter(on_samples, np.inf),
                [n / rate, (n - 1) / rate],
            ]
        )
        want = np.searchsorted(sample_times, times, side="left")
        np.testing.assert_array_equal(impact_samples(times, n, rate), want)
