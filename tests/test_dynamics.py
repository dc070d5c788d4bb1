"""Dynamics: dyn=/vel=/accent, hairpins, the orchestra's table and the solve stage.

Truth is independent of the solver: the energy integral of a drop under constant
forcing, scipy's solve_ivp with an event for a time-varying grip, hand-computed
hairpin levels, and the MIDI file and audio read back.
"""

import io
import math

import mido
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drumc import solve as solve_module
from drumc.compiler import compile_program_full
from drumc.dynamics import DEFAULT_ACCENT, DEFAULT_SPEEDS, LEVELS, velocity_speed
from drumc.errors import DrumcError, ErrorList
from drumc.frontend import program_from_text, rdp_strokes
from drumc.render.audio import render_onsets
from drumc.render.midi import VelocityCurve, build_midi

TABLE = dict(zip(LEVELS, DEFAULT_SPEEDS, strict=True))


def prog(text, file="p.drum"):
    return program_from_text(text, file)


def first_speeds(text):
    """(program, {note index: first onset speed as played})."""
    c = compile_program_full(prog(text))
    firsts: dict[int, float] = {}
    for onset in c.stream.onsets:
        firsts.setdefault(onset.note, onset.speed)
    return c, firsts


def error_of(text, file="p.drum"):
    with pytest.raises(DrumcError) as info:
        prog(text, file)
    e = info.value
    return e.errors[0] if isinstance(e, ErrorList) else e


def energy_speed(spec, grip=0.0):
    """First impact of a drop under constant forcing: ω² = ω0² + 2A(sin θ0 − sin θ_max)."""
    alpha, beta = spec.stick.gains
    a = alpha * 9.8 + beta * grip
    floor = spec.drum.theta_max(spec.stick)
    return math.sqrt(spec.omega0**2 + 2 * a * (math.sin(spec.theta0) - math.sin(floor)))


# ---------------------------------------------------------------- the solver
def test_every_level_on_single_within_1_percent_of_the_energy_integral():
    lines = ["origin 1s", "tempo 60"]
    lines += [f"i {bar}:1 single dyn={level}" for bar, level in enumerate(LEVELS, 1)]
    c, firsts = first_speeds("\n".join(lines))
    for note, level in zip(c.program.notes, LEVELS, strict=True):
        assert firsts[note.index] == pytest.approx(TABLE[level], rel=0.01)
        assert energy_speed(note.spec) == pytest.approx(TABLE[level], rel=0.01)
    assert c.verdict.errors == ()


@pytest.mark.parametrize("dur, stretch", [("1/4b", 0.25 / 0.454), ("1/2b", 0.5 / 0.454)])
def test_a_squeezed_stroke_is_solved_for_its_stretch(dur, stretch):
    # tempo 60: a beat is 1 s; the stretch scales the played speed by 1/stretch.
    c, firsts = first_speeds(f"origin 1s\ntempo 60\ni 1:1 single dur={dur} dyn=f")
    note = c.program.notes[0]
    assert note.stretch == pytest.approx(stretch)
    assert firsts[0] == pytest.approx(TABLE["f"], rel=0.01)
    assert energy_speed(note.spec) / note.stretch == pytest.approx(TABLE["f"], rel=0.01)
    # Unsolved, the same squeezed single hits at its own speed over the stretch.
    natural = energy_speed(rdp_strokes()["single"]) / stretch
    assert abs(natural - TABLE["f"]) > 0.05 * TABLE["f"]


def test_a_time_varying_grip_against_solve_ivp():
    c, firsts = first_speeds("origin 1s\ni 1s h2l_mf stretch=0.5 dyn=p")
    spec = c.program.notes[0].spec
    alpha, beta = spec.stick.gains
    floor = spec.drum.theta_max(spec.stick)

    def rhs(t, y):
        return [y[1], -math.cos(y[0]) * (alpha * 9.8 + beta * float(spec.grip(np.array([t]))[0]))]

    def head(t, y):
        return y[0] - floor

    head.terminal, head.direction = True, -1
    sol = solve_ivp(
        rhs,
        (0, 1),
        [spec.theta0, spec.omega0],
        events=head,
        rtol=1e-11,
        atol=1e-12,
        max_step=1e-3,
    )
    speed = abs(sol.y_events[0][0][1])
    assert speed / 0.5 == pytest.approx(TABLE["p"], rel=0.01)
    assert firsts[0] == pytest.approx(TABLE["p"], rel=0.01)


def test_a_throw_where_no_drop_from_rest_is_fast_enough():
    # mf accented asks 8 rad/s of single: above what it reaches from rest before
    # its restore, so the solver throws it down (omega0 < 0) from the highest start.
    c, firsts = first_speeds("origin 1s\ni 1s single dyn=mf accent")
    spec = c.program.notes[0].spec
    target = TABLE["mf"] * DEFAULT_ACCENT
    assert spec.omega0 < 0
    assert -spec.omega0 <= solve_module.THROW_SHARE * 5000 / 1000
    assert energy_speed(spec) == pytest.approx(target, rel=0.01)
    assert firsts[0] == pytest.approx(target, rel=0.01)
    assert c.verdict.errors == ()


def test_accent_alone_raises_the_stroke_s_own_speed():
    c, firsts = first_speeds("origin 1s\ni 1s single\ni 3s single accent")
    assert firsts[1] == pytest.approx(DEFAULT_ACCENT * firsts[0], rel=0.01)
    assert c.program.notes[0].spec == rdp_strokes()["single"]


def test_solutions_are_cached_on_disk(monkeypatch):
    text = "origin 1s\ni 1s gravity_mf dyn=p\ni 7s gravity_mf dyn=f"
    first = prog(text)

    def fail(spec):
        raise AssertionError("solved again instead of read from the cache")

    monkeypatch.setattr(solve_module, "first_impact", fail)
    again = prog(text)
    assert [n.spec for n in again.notes] == [n.spec for n in first.notes]


def test_targets_solved_side_by_side_are_the_ones_solved_in_turn(monkeypatch, tmp_path):
    # The solver shares out the targets the cache lacks to forked children; on one core
    # it solves them in turn in this process: the same starts either way.
    text = (
        "origin 1s\ndynamics 1s pp -> ff until 9s\n"
        + "".join(f"i {t}s gravity_mf\n" for t in range(1, 10))
        + "i 11s single dyn=mf accent\n"
    )
    monkeypatch.setenv("DRUMC_CACHE_DIR", str(tmp_path / "side-by-side"))
    side_by_side = prog(text)
    monkeypatch.setenv("DRUMC_CACHE_DIR", str(tmp_path / "in-turn"))
    monkeypatch.setattr(solve_module.forks, "cores", lambda: 1)
    in_turn = prog(text)
    starts = [(n.spec.theta0, n.spec.omega0) for n in side_by_side.notes]
    assert starts == [(n.spec.theta0, n.spec.omega0) for n in in_turn.notes]
    assert len(set(starts)) == len(starts)  # every note solved for its own target
    assert side_by_side.notes[-1].spec.omega0 < 0  # the accented single is a throw


def test_one_unstretched_target_at_two_stretches_shares_one_solved_drop():
    # vel=60 unstretched and vel=66 squeezed to the same unstretched speed u = v·s:
    # a stretched copy of one solved stroke plays both, each at its own speed.
    u, v = velocity_speed(60), velocity_speed(66)
    stretch = math.floor(u / v * 1e6) / 1e6
    assert solve_module.rounded(u) == solve_module.rounded(v * stretch)
    c, firsts = first_speeds(f"origin 1s\ni 1s single vel=60\ni 3s single vel=66 stretch={stretch}")
    a, b = c.program.notes
    assert a.spec is b.spec and a.spec.omega0 == 0.0
    assert firsts[0] == pytest.approx(u, rel=0.01)
    assert firsts[1] == pytest.approx(v, rel=0.01)
    assert energy_speed(b.spec) / stretch == pytest.approx(v, rel=0.01)
    # The drop is polished onto its step's speed, far inside the target's rounding.
    step_speed = 10 ** (solve_module.rounded(u) / solve_module.STEPS_PER_DECADE)
    assert solve_module.first_impact(a.spec)[1] == pytest.approx(step_speed, rel=1e-8)


# ---------------------------------------------------------------- hairpins
def test_hairpin_is_linear_in_decibels():
    # 60 bpm, 4/4: beat b at 1 + b s.  The hairpin runs over beats 0..8.
    text = """origin 1s
tempo 60
dynamics 1:1 p -> f until 3:1
i 1:1 single
i 1:3 single
i 2:1 single
i 2:3 single dyn=pp
i 3:1 single
i 4:1 single
"""
    c, firsts = first_speeds(text)
    p, f = TABLE["p"], TABLE["f"]
    expected = [p, p * (f / p) ** 0.25, math.sqrt(p * f), TABLE["pp"], f, f]
    assert [firsts[i] for i in range(6)] == pytest.approx(expected, rel=0.01)


def test_hairpin_fraction_is_counted_in_beats_through_a_tempo_ramp():
    text = """origin 1s
tempo 1:1 60 -> 120 until 3:1
dynamics 1:1 pp -> f until 3:1
i 2:1 single
"""
    _, firsts = first_speeds(text)
    assert firsts[0] == pytest.approx(math.sqrt(TABLE["pp"] * TABLE["f"]), rel=0.01)


def test_notes_before_the_first_mark_play_as_written():
    p = prog("origin 2s\ni 0.5s single\ndynamics 1:1 mf\ni 1:1 single\ni 2s single dyn=pp")
    assert p.notes[0].spec == rdp_strokes()["single"]
    assert energy_speed(p.notes[1].spec) == pytest.approx(TABLE["mf"], rel=0.01)
    assert energy_speed(p.notes[2].spec) == pytest.approx(TABLE["pp"], rel=0.01)


def test_marks_in_seconds_for_free_time():
    text = "dynamics 1s pp -> mf until 3s\ni 1s single\ni 2s single\ni 3s single"
    _, firsts = first_speeds(text)
    pp, mf = TABLE["pp"], TABLE["mf"]
    assert [firsts[i] for i in range(3)] == pytest.approx([pp, math.sqrt(pp * mf), mf], rel=0.01)


# ---------------------------------------------------------------- what follows
CRESCENDO = """origin 1s
tempo 120
dynamics 1:1 pp -> f until 5:1
repeat 16 1:1 every=1b {
  i 0 single dur=1/2b
}
i 6:1 single vel=40
i 7:1 single vel=90
"""


def test_midi_velocities_follow_the_crescendo_and_vel_comes_back():
    c = compile_program_full(prog(CRESCENDO))
    buffer = io.BytesIO()
    build_midi(c.stream).save(file=buffer)
    buffer.seek(0)
    velocities = [
        m.velocity
        for track in mido.MidiFile(file=buffer).tracks
        for m in track
        if m.type == "note_on" and m.velocity > 0
    ]
    crescendo = velocities[:16]
    assert all(b >= a for a, b in zip(crescendo, crescendo[1:], strict=False))
    assert crescendo[-1] - crescendo[0] >= 25
    assert velocities[16:] == [pytest.approx(40, abs=1), pytest.approx(90, abs=1)]


def test_audio_peaks_follow_the_crescendo():
    c = compile_program_full(prog(CRESCENDO))
    onsets = c.stream.onsets
    times, speeds = [o.time for o in onsets], [o.speed for o in onsets]
    audio = render_onsets(times, speeds, c.stream.duration, snares=False)
    firsts = sorted({o.note: o.time for o in reversed(onsets)}.values())[:16]
    peaks = [np.abs(audio[int(t * 44100) : int((t + 0.02) * 44100)]).max() for t in firsts]
    assert all(b > a for a, b in zip(peaks, peaks[1:], strict=False))


def test_velocity_speed_inverts_the_midi_curve():
    curve = VelocityCurve()
    assert [int(curve([velocity_speed(n)])[0]) for n in range(1, 128)] == list(range(1, 128))


# ---------------------------------------------------------------- the language
def test_note_options_parse_and_carry():
    p = prog("origin 1s\ni 1s single dyn=pp accent\ni + .\ni 3s single vel=64 accent=no")
    first, carried, third = (n.dynamic for n in p.notes)
    assert (first.speed, first.label, first.accent) == (TABLE["pp"], "dyn=pp", DEFAULT_ACCENT)
    assert carried == first
    assert third.speed == pytest.approx(0.3 * 100 ** (63 / 126)) and third.accent == 1.0


@pytest.mark.parametrize(
    "line, column, words",
    [
        ("i 1s single dyn=loud", 17, "dyn must be a dynamic level"),
        ("i 1s single vel=0", 13, "vel is a MIDI velocity, a whole number in 1..127"),
        ("i 1s single vel=128", 13, "1..127"),
        ("i 1s single vel=64.5", 13, "whole number"),
        ("i 1s single vel=64ms", 13, "whole number"),
        ("i 1s single dyn=p vel=30", 19, "give dyn= or vel=, not both"),
        ("i 1s single accent=maybe", 13, "accent is a flag"),
        ("dynamics 1:1 loud", 14, "a dynamics mark must be a dynamic level"),
        ("dynamics 1:1 p -> lod until 2:1", 19, "a hairpin's end must be a dynamic level"),
        ("dynamics 2:1 p -> f until 1:1", 27, "a hairpin must end after it starts"),
        ("dynamics 1:1 p -> f until 2s", 27, "same units"),
        ("dynamics + p", 10, "a dynamics mark is at a bar:beat"),
    ],
)
def test_bad_dynamics_are_errors_at_line_and_column(line, column, words):
    error = error_of(f"origin 1s\n{line}\n")
    assert words in error.message
    assert (error.span.file, error.span.line, error.span.column) == ("p.drum", 2, column)
    assert f"p.drum:2:{column}: error:" in error.format()


def test_a_level_name_suggests_the_closest():
    assert "'mf'" in (error_of("i 1s single dyn=mff").hint or "")


def test_a_mark_inside_a_hairpin_is_an_error():
    error = error_of("dynamics 1:1 p -> f until 5:1\ndynamics 3:1 ff\ni 1:1 single")
    assert error.span.line == 2 and "inside the hairpin of line 1" in error.message


def test_an_orchestra_overrides_the_table(tmp_path):
    (tmp_path / "mine.orc").write_text('include "rdp"\ndynamics pp=3rad/s accent=1.5\n')
    score = tmp_path / "s.drum"
    text = 'orchestra "mine"\ni 1s single dyn=pp\ni 3s single dyn=p accent\n'
    score.write_text(text)
    p = program_from_text(text, str(score))
    assert p.notes[0].dynamic.speed == 3.0
    assert p.notes[1].dynamic.speed == TABLE["p"] and p.notes[1].dynamic.accent == 1.5
    assert energy_speed(p.notes[0].spec) == pytest.approx(3.0, rel=0.01)


@pytest.mark.parametrize(
    "line, words",
    [
        ("dynamics p=1rad/s", "dynamics levels run soft to loud: pp (2.2 rad/s) must be below p"),
        ("dynamics loud=3rad/s", "dynamics takes the levels"),
        ("dynamics accent=5", "accent is a factor in [1, 4]"),
        ("dynamics pp=3m", "speed"),
    ],
)
def test_bad_orchestra_tables(tmp_path, line, words):
    (tmp_path / "bad.orc").write_text(f'include "rdp"\n{line}\n')
    text = 'orchestra "bad"\ni 1s single\n'
    error = error_of(text, str(tmp_path / "s.drum"))
    assert words in error.message and error.span.line == 2
    assert error.span.file.endswith("bad.orc")


# ---------------------------------------------------------------- unreachable
def test_too_loud_names_the_reachable_range():
    error = error_of("origin 1s\ni 1s single dyn=fff accent")
    assert (error.span.line, error.span.column) == (2, 1)
    assert error.message.startswith(
        "dyn=fff with accent asks 'single' for a first impact at 11.1 rad/s"
    )
    assert "it reaches 0.00881..8.99 rad/s (MIDI velocity 1..94)" in error.message
    assert "shorter dur=" in error.hint


def test_too_soft_names_the_reachable_range():
    error = error_of("i 1s single stretch=0.01 vel=1")
    assert "asks 'single' at stretch 0.01 for a first impact at 0.3 rad/s" in error.message
    assert "it reaches 0.881..60 rad/s (MIDI velocity 30..127)" in error.message
    assert "longer dur=" in error.hint


def test_unreachable_notes_are_reported_together():
    with pytest.raises(ErrorList) as info:
        prog("origin 1s\ni 1s single dyn=fff accent\ni 3s single\ni 5s single stretch=3 dyn=f")
    assert [e.span.line for e in info.value.errors] == [2, 4]


@pytest.mark.parametrize(
    "note, words",
    [
        ("i 1s single dyn=p range=head..0.3rad", "range= rescales the solved stroke"),
        ("i 1s single dyn=p reverse", "a reversed 'single' cannot take dyn=p"),
        ("i 1s prep dyn=p", "'prep' is a SigmoidStroke"),
    ],
)
def test_dynamics_that_cannot_be_solved(note, words):
    error = error_of(f"origin 1s\n{note}")
    assert words in error.message and error.span.line == 2


def test_faster_than_the_controller_allows_is_unreachable(tmp_path):
    (tmp_path / "loud.orc").write_text('include "rdp"\ndynamics fff=70rad/s\n')
    text = 'orchestra "loud"\ni 1s single stretch=0.1 dyn=fff\n'
    error = error_of(text, str(tmp_path / "s.drum"))
    assert "for a first impact at 70 rad/s" in error.message
    assert error.message.endswith("it reaches 0.0881..60 rad/s (MIDI velocity 1..127)")


def test_marks_pass_over_notes_they_cannot_be_solved_for():
    text = """origin 1s
dynamics mf
i 1s prep
i 7s single range=head..0.3rad
i 9s single reverse
i 11s single
"""
    p = prog(text)
    strokes = rdp_strokes()
    assert [n.spec for n in p.notes[:3]] == [strokes["prep"], strokes["single"], strokes["single"]]
    assert energy_speed(p.notes[3].spec) == pytest.approx(TABLE["mf"], rel=0.01)
