"""TempoMap against hand-computed values and numerical quadrature of 60/bpm."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from drumc.errors import ParameterError
from drumc.timing import MeterChange, TempoMap, TempoPoint


def test_default_is_sixty_bpm_in_four_four():
    tm = TempoMap()
    assert tm.seconds(4.0) == 4.0
    assert tm.bar_beat_to_beats(2, 1) == 4.0
    assert tm.meter_events() == [(0.0, 4, 4)]


def test_constant_tempo_and_origin():
    tm = TempoMap([TempoPoint(0, 72)], origin=2.0)
    assert tm.seconds(6) == pytest.approx(2.0 + 6 * 60 / 72)
    assert tm.beats(2.0 + 5.0) == pytest.approx(5.0 * 72 / 60)
    # before beat 0 (free time ahead of bar 1) the first tempo is extrapolated
    assert tm.seconds(-1) == pytest.approx(2.0 - 60 / 72)


def test_instant_change():
    tm = TempoMap([TempoPoint(0, 60), TempoPoint(4, 120)])
    assert tm.seconds(4) == pytest.approx(4.0)
    assert tm.seconds(8) == pytest.approx(6.0)
    assert tm.bpm(5) == 120


def _quadrature(v, w, b0, b1, b):
    return quad(lambda x: 60.0 / (v + (w - v) * (x - b0) / (b1 - b0)), b0, b)[0]


@pytest.mark.parametrize("v, w", [(72, 96), (120, 60), (60, 61)])
def test_ramp_matches_quadrature(v, w):
    tm = TempoMap([TempoPoint(0, v), TempoPoint(16, v, w, 32)])
    for b in (17.0, 20.5, 31.9, 32.0):
        expected = 16 * 60 / v + _quadrature(v, w, 16, 32, b)
        assert tm.seconds(b) == pytest.approx(expected, rel=1e-12)
    # after the ramp the final tempo holds
    assert tm.seconds(40) - tm.seconds(32) == pytest.approx(8 * 60 / w)


def test_ramp_closed_form_by_hand():
    # 60 -> 120 bpm over 4 beats: r = 15 bpm/beat, t(4) = 60/15 ln 2 = 4 ln 2 s
    tm = TempoMap([TempoPoint(0, 60, 120, 4)])
    assert tm.seconds(4) == pytest.approx(4 * math.log(2), rel=1e-14)


def test_beats_inverts_seconds_on_arrays():
    tm = TempoMap([TempoPoint(0, 80), TempoPoint(8, 80, 140, 24), TempoPoint(30, 50, 90, 38)])
    beats = np.linspace(-2, 60, 1001)
    assert np.allclose(tm.beats(tm.seconds(beats)), beats, atol=1e-9)
    assert np.all(np.diff(tm.seconds(beats)) > 0)


def test_tempo_events_reproduce_the_clock_at_step_boundaries():
    tm = TempoMap([TempoPoint(0, 72), TempoPoint(16, 72, 96, 32), TempoPoint(40, 120)])
    events = tm.tempo_events(step_beats=0.5)
    # Integrate the piecewise-constant steps and compare with the exact map.
    beats = [b for b, _ in events] + [50.0]
    t = 0.0
    for (b, bpm), nxt in zip(events, beats[1:], strict=True):
        t += (nxt - b) * 60 / bpm
        assert t == pytest.approx(tm.seconds(nxt), rel=1e-12)
    assert events[0] == (0.0, 72.0) and events[-1] == (40.0, 120.0)
    assert len([e for e in events if 16 <= e[0] < 32]) == 32


def test_meters_and_bar_beats():
    tm = TempoMap(meters=[MeterChange(1, 4, 4), MeterChange(3, 3, 4), MeterChange(5, 6, 8)])
    assert tm.bar_beat_to_beats(2, 3.5) == 6.5
    assert tm.bar_beat_to_beats(3, 1) == 8.0
    assert tm.bar_beat_to_beats(4, 3) == 13.0
    assert tm.bar_beat_to_beats(5, 4) == 14.0 + 1.5  # in 6/8 a beat is an eighth note
    assert tm.bar_beat_to_beats(6, 1) == 17.0
    assert tm.meter_events() == [(0.0, 4, 4), (8.0, 3, 4), (14.0, 6, 8)]
    assert tm.beats_to_bar_beat(13.0) == (4, 3.0)
    assert tm.beats_to_bar_beat(15.5) == (5, 4.0)


@pytest.mark.parametrize("bar, beat", [(3, 4), (1, 5), (1, 0.5), (0, 1)])
def test_bar_check(bar, beat):
    tm = TempoMap(meters=[MeterChange(3, 3, 4)])
    with pytest.raises(ParameterError):
        tm.bar_beat_to_beats(bar, beat)


@pytest.mark.parametrize(
    "tempos, message",
    [
        ([TempoPoint(0, 0.5)], "tempo must be in"),
        ([TempoPoint(0, 60), TempoPoint(0, 90)], "two tempo changes"),
        ([TempoPoint(0, 60, 90, 8), TempoPoint(4, 120)], "overlaps"),
        ([TempoPoint(4, 60, 90, 2)], "must end after"),
    ],
)
def test_tempo_errors(tempos, message):
    with pytest.raises(ParameterError, match=message):
        TempoMap(tempos)


def test_meter_errors():
    with pytest.raises(ParameterError, match="denominator"):
        TempoMap(meters=[MeterChange(1, 3, 5)])
    with pytest.raises(ParameterError, match="two meter changes"):
        TempoMap(meters=[MeterChange(2, 3, 4), MeterChange(2, 4, 4)])


def test_scalar_and_array_paths_agree():
    tm = TempoMap([TempoPoint(0, 80), TempoPoint(8, 80, 140, 24), TempoPoint(30, 50)], origin=3.0)
    beats = np.linspace(-3, 50, 107)
    assert np.allclose([tm.seconds(float(b)) for b in beats], tm.seconds(beats), rtol=1e-13)
    times = tm.seconds(beats)
    assert np.allclose([tm.beats(float(t)) for t in times], tm.beats(times), rtol=1e-13, atol=1e-12)
