"""Units: every written quantity becomes the right SI float, or a clear error."""

import math

import pytest

from drumc.errors import SourceError, Span
from drumc.lang.parser import parse_quantity_text
from drumc.lang.units import convert, convert_samples, time_or_beats


def Q(text):
    return parse_quantity_text(text, Span("u.orc", 1, 1))


@pytest.mark.parametrize(
    "text, kind, si",
    [
        ("0.39m", "length", 0.39),
        ("27cm", "length", 0.27),
        ("70mm", "length", 0.07),
        ("0.39", "length", 0.39),
        ("37.3g", "mass", 0.0373),
        ("0.0373kg", "mass", 0.0373),
        ("90deg", "angle", math.pi / 2),
        ("0.5rad", "angle", 0.5),
        ("180deg/s", "speed", math.pi),
        ("60rad/s", "speed", 60.0),
        ("5000rad/s²", "angular_accel", 5000.0),
        ("189m/s²", "accel", 189.0),
        ("189m/s^2", "accel", 189.0),
        ("189m/s2", "accel", 189.0),
        ("12.5s", "time", 12.5),
        ("800ms", "time", 0.8),
        ("300smp", "time", 0.3),
        ("1kHz", "frequency", 1000.0),
        ("1000Hz", "frequency", 1000.0),
        ("5%", "fraction", 0.05),
        ("0.05", "fraction", 0.05),
        ("1/4", "number", 0.25),
        ("1.5e-3s", "time", 0.0015),
    ],
)
def test_conversion_to_si(text, kind, si):
    assert convert(Q(text), kind, rate=1000) == pytest.approx(si, rel=1e-12)


def test_samples_follow_the_rate():
    assert convert(Q("300smp"), "time", rate=500) == pytest.approx(0.6)
    assert convert_samples(Q("5s"), 1000) == 5000
    assert convert_samples(Q("454ms"), 1000) == 454
    assert convert_samples(Q("454smp"), 1000) == 454
    assert convert_samples(Q("454"), 1000) == 454


def test_fractional_sample_count_is_an_error():
    with pytest.raises(SourceError, match="whole number"):
        convert_samples(Q("2.5smp"), 1000)


def test_beats_stay_beats():
    assert time_or_beats(Q("1/3b")) == ("b", pytest.approx(1 / 3))
    assert time_or_beats(Q("250ms")) == ("s", pytest.approx(0.25))
    assert time_or_beats(Q("2")) == ("s", 2.0)


def test_wrong_unit_names_the_kind_and_its_units():
    with pytest.raises(SourceError) as info:
        convert(Q("3kg"), "angle")
    message = info.value.message
    assert "expected an angle" in message and "deg" in message and "rad" in message
    assert "'3kg'" in message
    assert info.value.span.file == "u.orc"


def test_unknown_unit_is_an_error():
    with pytest.raises(SourceError, match="expected a length"):
        convert(Q("3furlong"), "length")


def test_fraction_with_zero_denominator():
    with pytest.raises(SourceError, match="division by zero"):
        Q("1/0b")
