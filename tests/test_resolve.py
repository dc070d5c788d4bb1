"""Orchestra and score resolution: inheritance, families, includes, errors."""

import dataclasses
import math

import pytest

from drumc.errors import DrumcError, ErrorList, SourceError
from drumc.frontend import rdp_strokes
from drumc.lang.parser import parse_orchestra, parse_score
from drumc.lang.resolve import load_orchestra, resolve_orchestra
from drumc.lang.score import resolve_score
from drumc.models import MODELS
from drumc.physics.profiles import Constant, Curve, Pulse, Sum
from drumc.physics.spec import BounceStroke, OscillatorStroke, Restore, SigmoidStroke
from drumc.physics.stick import MINIBALL, SNARE, Stick


def orc(text, file="t.orc"):
    return resolve_orchestra(parse_orchestra(text, file))


def errors_of(text):
    with pytest.raises(DrumcError) as info:
        orc(text)
    error = info.value
    return error.errors if isinstance(error, ErrorList) else [error]


def test_every_engine_field_can_be_set():
    for model in MODELS.values():
        attrs = {attr for attr, _ in model.fields.values()}
        assert attrs == {f.name for f in dataclasses.fields(model.spec)}, model.name


def test_geometry_and_stroke_fields_in_units():
    o = orc(
        "stick s length=39cm pivot=270mm com=0.075m thumb=1cm mass=37.3g\n"
        "drum d height=7cm restitution=86%\n"
        "stroke a stick=s drum=d theta0=10deg omega0=-1rad/s grip=20m/s² length=2s rate=500Hz\n"
    )
    assert o.sticks["s"] == Stick(0.39, 0.27, 0.075, 0.01, 0.0373)
    assert o.drums["d"].restitution == pytest.approx(0.86)
    a = o.strokes["a"]
    assert a.theta0 == pytest.approx(math.radians(10))
    assert (a.omega0, a.grip, a.rate, a.length_samples) == (-1.0, Constant(20.0), 500, 1000)


def test_inheritance_copies_and_overrides():
    o = orc(
        "stroke base theta0=0.2rad grip=curve(0s 10, step 1s 50, exp 2s 5) length=3000smp\n"
        "stroke child from=base theta0=0.4rad\n"
        "stroke grandchild from=child restore=restore(target=0.1rad duration=200ms after=2)\n"
    )
    base, child, grand = (o.strokes[n] for n in ("base", "child", "grandchild"))
    assert base.grip == Curve(((0, 10), (1, 50), (2, 5)), ("step", "exp"))
    assert child == dataclasses.replace(base, theta0=0.4)
    assert grand == dataclasses.replace(child, restore=Restore(0.1, 0.2, after_impacts=2))


def test_models_sigmoid_and_oscillator():
    o = orc(
        "stroke s model=sigmoid start=head end=10deg length=1s\n"
        "stroke o model=oscillator stiffness=curve(0s 100, 1s 400) damping=2 y0=-4rad "
        "constraint=0.1rad restitution=0.4 hits=[0.2s 0.5rad, 0.6s 1rad]\n"
    )
    assert o.strokes["s"] == SigmoidStroke(SNARE.theta_max(MINIBALL), math.radians(10), 1000)
    osc = o.strokes["o"]
    assert isinstance(osc, OscillatorStroke)
    assert osc.hits == ((0.2, 0.5), (0.6, 1.0)) and osc.constraint == 0.1 and osc.y0 == -4.0


def test_sums_and_pulses():
    o = orc("stroke p grip=9.8 + pulse(period=0.4s duty=5% amp=189 phase=10ms)\n")
    assert o.strokes["p"].grip == Sum((Constant(9.8), Pulse(0.4, 0.05, 189.0, phase=0.01)))


def test_family_generates_each_level():
    o = orc(
        "stroke _t theta0=0\n"
        "family g pp..f from=_t theta0=0rad..0.4rad grip=10 grip_scale=[1, 2, 3, 4, 5]\n"
        "family h p..mf theta0=[1deg, 2deg, 3deg]\n"
    )
    assert [n for n in o.strokes if n.startswith("g_")] == ["g_pp", "g_p", "g_mp", "g_mf", "g_f"]
    assert [o.strokes[f"g_{lv}"].theta0 for lv in ("pp", "mf", "f")] == pytest.approx([0, 0.3, 0.4])
    assert o.strokes["g_mp"].grip == Constant(30.0)
    assert o.strokes["h_mf"].theta0 == pytest.approx(math.radians(3))
    assert "_t" not in o.strokes  # templates are not playable


def test_controller_block():
    o = orc(
        "controller arm rate=1kHz counts_per_rev=4096 zero=100 direction=-1 float "
        "min_angle=-20deg max_angle=1rad max_speed=30rad/s max_accel=2000rad/s²\n"
    )
    c = o.controller()
    assert c.counts_per_rad == pytest.approx(4096 / (2 * math.pi))
    assert (c.zero, c.direction, c.integer, c.max_speed, c.name) == (100, -1, False, 30, "arm")
    assert c.min_angle == pytest.approx(math.radians(-20))


def test_include_relative_and_cycle(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.orc").write_text('include "sub/b.orc"\nstroke a from=b\n')
    (tmp_path / "sub" / "b.orc").write_text('include "c.orc"\nstroke b from=c theta0=0.1\n')
    (tmp_path / "sub" / "c.orc").write_text("stroke c theta0=0.2 length=100\n")
    o = load_orchestra(tmp_path / "a.orc")
    assert o.strokes["a"] == BounceStroke(theta0=0.1, length_samples=100)
    (tmp_path / "sub" / "c.orc").write_text('include "../a.orc"\nstroke c theta0=0.2\n')
    with pytest.raises(DrumcError) as info:
        load_orchestra(tmp_path / "a.orc")
    assert "include cycle: a.orc -> b.orc -> c.orc -> a.orc" in info.value.format()


def test_include_of_shipped_orchestra():
    o = orc('include "rdp"\nstroke loud from=gravity_f theta0=0.6rad\n')
    assert o.strokes["loud"] == dataclasses.replace(rdp_strokes()["gravity_f"], theta0=0.6)


def test_all_semantic_errors_are_collected_with_positions():
    errors = errors_of(
        "stroke a stik=miniball\n"
        "stroke b theta0=3kg\n"
        "stroke c from=bb\n"
        "stick s length=1m pivot=2m com=1cm thumb=1cm mass=1g\n"
        "stroke d model=sigmoidd\n"
        "family g pp..fff theta0=[1, 2]\n"
    )
    assert [e.span.line for e in errors] == [1, 2, 3, 4, 5, 6]
    assert all(isinstance(e, SourceError) for e in errors)
    assert errors[0].hint == "did you mean 'stick'?"
    assert "expected an angle" in errors[1].message
    assert "unknown stroke 'bb'" in errors[2].message and "'b'" in errors[2].hint
    assert "pivot must lie on the stick" in errors[3].message  # ParameterError at its line
    assert errors[4].hint == "did you mean 'sigmoid'?"
    assert "one value per dynamic level (7)" in errors[5].message


def test_duplicate_and_bad_values():
    errors = errors_of(
        "stroke a theta0=1\nstroke a theta0=2\n"
        "stroke p grip=pulse(period=0s duty=5% amp=1)\n"
        "stroke q grip=curve(1s 1, 0.5s 2)\n"
        "stroke r length=-3\n"
    )
    messages = [e.message for e in errors]
    assert "already declared at t.orc:1:1" in messages[0]
    assert "pulse period must be at least 1 ms" in messages[1]
    assert "increase strictly" in messages[2]
    assert "length must be in [1," in messages[3]


def score(text, orchestra=None):
    return resolve_score(parse_score(text, "s.drum"), orchestra)


def score_errors(text):
    with pytest.raises(DrumcError) as info:
        score(text)
    error = info.value
    return error.errors if isinstance(error, ErrorList) else [error]


def test_score_unknown_names_suggest():
    errors = score_errors("i 1s gravty_f\ni 2s single strech=2\nplay motf 3s\nmotif motif1 {\n}\n")
    assert "unknown stroke 'gravty_f'" in errors[0].message and "gravity_f" in errors[0].hint
    assert "strech" in errors[1].message and "stretch" in errors[1].hint
    assert "unknown motif 'motf'" in errors[2].message and "motif1" in errors[2].hint


def test_score_overrides_make_a_variant():
    r = score("i 1s gravity_f theta0=0.3rad grip=50m/s²")
    spec = r.events[0].spec
    assert spec == dataclasses.replace(rdp_strokes()["gravity_f"], theta0=0.3, grip=Constant(50.0))


def test_score_override_out_of_range_is_reported_at_the_note():
    errors = score_errors("i 1s prep length=0\ni 2s single drum=tom\n")
    assert errors[0].span.line == 1 and "length must be" in errors[0].message
    assert errors[1].span.line == 2 and "unknown drum 'tom'" in errors[1].message


def test_carry_errors():
    errors = score_errors("i 1s . \ni 2s single range=.\ni 3s single\ni 4s single range=.\n")
    assert "nothing to carry" in errors[0].message and errors[0].span.line == 1
    assert "nothing to carry" in errors[1].message
    assert "previous note has no range=" in errors[2].message and errors[2].span.line == 4


def test_score_semantic_errors_collected():
    errors = score_errors(
        "meter 3/5\ntempo 0\ni 1:5 single\ni 1s single stretch=0\ni 2s single dur=1s stretch=2\n"
        "rest 1s 0s\nrepeat 0 {\n i 0 single\n}\n"
    )
    lines = [e.span.line for e in errors]
    assert lines == [1, 2, 4, 5, 6, 7] or lines == sorted(lines)
    text = "\n".join(e.message for e in errors)
    for fragment in (
        "denominator",
        "tempo must be in",
        "stretch must be in",
        "not both",
        "rest duration must be > 0",
        "repeat count",
    ):
        assert fragment in text


def test_bar_check_in_a_score():
    errors = score_errors("meter 3/4\ni 1:4 single\n")
    assert "beat must be in [1, 4)" in errors[0].message
    assert (errors[0].span.line, errors[0].span.column) == (2, 3)


def test_too_many_notes_is_caught_before_expansion():
    text = (
        "motif m {\n"
        + "i + single\n" * 10
        + "}\nrepeat 100000 {\n play m +\n}\nrepeat 2 {\n play m +\n}\n"
    )
    errors = score_errors(text)
    assert "more than 1000000 notes" in errors[0].message


def test_motif_recursion_is_an_error():
    errors = score_errors("motif a {\n play b 0\n}\nmotif b {\n play a 0\n}\nplay a 0s\n")
    assert "motif plays itself: a -> b -> a" in errors[0].message


def test_templates_are_not_playable_and_names_point_at_the_stroke():
    errors = score_errors("i 1s _drop\ni 2s gravty_f\n")
    assert "'_drop' is a template" in errors[0].message
    assert (errors[1].span.line, errors[1].span.column, errors[1].span.end_column) == (2, 6, 14)


def test_diamond_include_reads_a_file_once(tmp_path):
    (tmp_path / "base.orc").write_text("stroke b theta0=0.1\n")
    (tmp_path / "l.orc").write_text('include "base"\nstroke l from=b\n')
    (tmp_path / "r.orc").write_text('include "base"\nstroke r from=b\n')
    (tmp_path / "top.orc").write_text('include "l"\ninclude "r"\n')
    assert set(load_orchestra(tmp_path / "top.orc").strokes) == {"b", "l", "r"}


def test_several_controllers_need_a_choice(tmp_path):
    (tmp_path / "two.orc").write_text('include "rdp"\ncontroller slow from=rdp max_speed=10rad/s\n')
    (tmp_path / "a.drum").write_text('orchestra "two"\ni 1s single\n')
    (tmp_path / "b.drum").write_text('orchestra "two"\ncontroller slow\ni 1s single\n')
    (tmp_path / "c.drum").write_text('orchestra "two"\ncontroller slo\ni 1s single\n')
    with pytest.raises(DrumcError, match="several controllers"):
        resolve_score(parse_score((tmp_path / "a.drum").read_text(), str(tmp_path / "a.drum")))
    b = resolve_score(parse_score((tmp_path / "b.drum").read_text(), str(tmp_path / "b.drum")))
    assert b.controller.max_speed == 10 and b.controller.name == "slow"
    with pytest.raises(DrumcError) as info:
        resolve_score(parse_score((tmp_path / "c.drum").read_text(), str(tmp_path / "c.drum")))
    assert info.value.hint == "did you mean 'slow'?"


@pytest.mark.parametrize(
    "line, fragment",
    [
        ("stroke a grip=pulse(period=1s duty=5%)", "pulse(...) needs amplitude"),
        ("stroke a grip=pulse(period=1s duty=5% amp=1 phse=0)", "pulse(...) takes"),
        ("stroke a restore=restore(at=1s after=2)", "at= or after=, not both"),
        ("stroke a restore=restore(duration=0s)", "restore duration must be > 0"),
        ("stroke a restore=3", "must be restore("),
        ("stroke a grip=curve(0s)", "a curve point is"),
        ("stroke a grip=curve(0s 1, exp 1s 0)", "exp segment"),
        ("stroke a grip=wobble(1)", "must be a number, curve(...), pulse(...)"),
        ("stroke a model=oscillator hits=[1s]", "a hit is TIME AMPLITUDE"),
        ("stroke a model=oscillator constraint_side=upwards", "must be one of upper, lower"),
        ("stroke a stick=nosuch", "unknown stick 'nosuch'"),
        ("stroke a rate=0.5Hz", "whole number of Hz"),
        ("stroke a length=2.5smp", "whole number"),
        ("stroke a theta0", "theta0 needs a value"),
        ("controller c direction=2", "direction must be 1 or -1"),
        ("controller c min_angle=1rad max_angle=0rad", "min_angle must be below max_angle"),
        ("controller c speed=3", "a controller has no field 'speed'"),
        ("family f pp..zz theta0=0", "unknown dynamic level 'zz'"),
        ("family f f..pp theta0=0", "soft to loud"),
        ("stick s length=1m", "needs pivot, com, thumb, mass"),
        # absurd profiles would make the engine crawl for minutes: refused at the value
        ("stroke a gravity=-1e9m/s²", "in [-1e+06, 1e+06] m/s², got -1e+09"),
        ("stroke a gravity=-1e5m/s²", "gravity values must be in [-10000, 10000], got -100000"),
        ("stroke a grip=9.8 + 20000", "grip values must be in [-10000, 10000], got 20000"),
        ("stroke a grip=curve(0s 10, 1s 2e4)", "grip values must be in"),
        ("stroke a grip=pulse(period=1s duty=5% amp=-2e4)", "grip values must be in"),
        ("stroke a model=oscillator stiffness=-1", "stiffness values must be in [0, 1e+06]"),
        ("stroke a model=oscillator damping=2e4", "damping values must be in [0, 10000]"),
    ],
)
def test_value_errors(line, fragment):
    errors = errors_of(line + "\n")
    assert fragment in errors[0].message
    assert errors[0].span.line == 1


def test_score_errors_come_in_line_order():
    # meters are checked before tempos, but the report follows the file
    errors = score_errors("tempo 0\nmeter 3/5\ni 1s singel\ntempo 2000\n")
    assert [(e.span.line, e.span.column) for e in errors] == [(1, 1), (2, 7), (3, 6), (4, 1)]


def test_family_line_errors_are_reported_once_not_per_level():
    errors = errors_of("family roll pp..f from=singel theta0=-0.15rad..0.35rad\n")
    assert [(e.span.line, e.span.column) for e in errors] == [(1, 24)]
    assert "unknown stroke 'singel'" in errors[0].message


def test_unknown_parent_does_not_hide_the_declarations_own_errors():
    errors = errors_of("stick heavy from=minibal mass=50kgs\n")
    assert [(e.span.line, e.span.column) for e in errors] == [(1, 18), (1, 31)]
    assert "unknown stick 'minibal'" in errors[0].message
    assert "expected a mass" in errors[1].message


@pytest.mark.parametrize(
    "field", ["max_speed=-1rad/s", "max_accel=0rad/s²", "counts_per_rev=0", "counts_per_rad=-5"]
)
def test_controller_limits_and_scaling_must_be_positive(field):
    (error,) = errors_of(f"controller c {field}\n")
    assert "must be a positive number" in error.message
    assert error.span.column == len("controller c ") + 1


def test_a_note_option_or_override_given_twice_is_an_error():
    errors = score_errors("i 1s single theta0=0.1rad theta0=0.2rad\ni 2s single reverse reverse\n")
    assert [(e.span.line, e.span.column) for e in errors] == [(1, 27), (2, 21)]
    assert "'theta0' is given twice" in errors[0].message
    assert "'reverse' is given twice" in errors[1].message


def test_one_controller_statement_per_score():
    (error,) = score_errors("controller rdp\ncontroller rdp\ni 1s single\n")
    assert "only one controller statement" in error.message and error.span.line == 2


def test_using_a_stick_whose_declaration_failed_is_not_an_unknown_name():
    errors = errors_of("stick heavy from=minibal\nstroke thud stick=heavy drum=snar\n")
    assert [e.span.line for e in errors] == [1, 2, 2]
    assert "stick 'heavy' cannot be used: its declaration has errors" in errors[1].message
    assert "unknown drum 'snar'" in errors[2].message
