"""Ornaments at the note: spacing=, grace=, bounces=, over= and a level, designed at build time.

Truth is the score itself: each hit's wanted time is computed here by hand from
the tempo (bar:beat → seconds) and the asked spacing, each wanted speed from
the orchestra's dynamics table; the achieved hits are read back from the
built onsets.csv (the real command line) or the compiled stream.
"""

import csv
import math
import re

import pytest
from cli_run import drumc

from drumc import ornament
from drumc.compiler import compile_program_full, compile_score
from drumc.dynamics import DEFAULT_SPEEDS, LEVELS
from drumc.errors import DrumcError, ErrorList
from drumc.frontend import program_from_text, rdp_strokes

TABLE = dict(zip(LEVELS, DEFAULT_SPEEDS, strict=True))
HEAD = "origin 1s\ntempo 100\nmeter 4/4\nanchor impact\n"
BAR = 2.4  # s: a 4/4 bar at 100 bpm
MS = 1e-3


def bar(n: int, beat: float = 1.0) -> float:
    """The time of n:beat in HEAD's score (bar 1 at 1 s)."""
    return 1.0 + (n - 1) * BAR + (beat - 1) * 0.6


def built_hits(tmp_path, text: str) -> dict[int, list[tuple[float, float]]]:
    """{note index: [(time s, speed rad/s), …]} from the onsets.csv of `drumc build`."""
    score = tmp_path / "orn.drum"
    score.write_text(text)
    run = drumc("build", score, "-o", tmp_path / "out", "--only", "onsets")
    assert run.returncode == 0, run.stderr
    hits: dict[int, list[tuple[float, float]]] = {}
    with open(tmp_path / "out" / "orn.onsets.csv", newline="") as handle:
        for row in csv.DictReader(handle):
            hits.setdefault(int(row["note"]), []).append(
                (float(row["time_s"]), float(row["speed_rad_s"]))
            )
    return hits


def assert_hits(achieved, times, speeds):
    """Every hit within 1 ms and 2 % of its target (a None speed is free)."""
    assert len(achieved) == len(times)
    for (t, v), want_t, want_v in zip(achieved, times, speeds, strict=True):
        assert abs(t - want_t) <= 1 * MS, (t, want_t)
        if want_v is not None:
            assert v == pytest.approx(want_v, rel=0.02)


def error_of(text: str):
    with pytest.raises(DrumcError) as info:
        program_from_text(text, "o.drum")
    e = info.value
    return e.errors if isinstance(e, ErrorList) else [e]


def test_targets_at_the_note_from_the_built_onsets(tmp_path):
    hits = built_hits(
        tmp_path,
        HEAD + "i 2:1 flam spacing=30ms grace=pp dyn=f\n"
        "i 3:1 drag spacing=20ms\n"
        "i 4:1 double spacing=60ms\n"
        "i 5:1 buzz bounces=9 over=1/4b\n",
    )
    # The flam: the grace 30 ms before the beat at pp, the main hit on it at f.
    assert_hits(hits[0], [bar(2) - 0.030, bar(2)], [TABLE["pp"], TABLE["f"]])
    # The drag keeps its own levels (1.2, 1.2, 4.6 rad/s: orchestra/rdp.orc).
    assert_hits(hits[1], [bar(3) - 0.040, bar(3) - 0.020, bar(3)], [1.2, 1.2, 4.6])
    # The double's two hits stay equal, now 60 ms apart.
    assert_hits(hits[2], [bar(4), bar(4) + 0.060], [4.0, 4.0])
    # Nine bounces over a quarter beat (0.15 s): 1/9 of it apart, the first one at 3.
    gap = 0.15 / 9
    assert_hits(hits[3], [bar(5) + k * gap for k in range(9)], [3.0] + [None] * 8)
    # ... and the free bounces after it decay by the head's restitution each.
    speeds = [v for _, v in hits[3]]
    for a, b in zip(speeds, speeds[1:], strict=False):
        assert b / a == pytest.approx(0.86, rel=0.02)


def test_a_level_on_an_ornament_sets_its_main_hit_and_keeps_its_spacing():
    text = HEAD + (
        "i 1:1 flam dyn=ff\n"
        "dynamics 2:1 pp -> ff until 4:1\n"
        "i 2:1 double\ni 3:1 double accent\ni 4:1 drag\n"
    )
    c = compile_program_full(program_from_text(text))
    hits: dict[int, list] = {}
    for o in c.stream.onsets:
        hits.setdefault(o.note, []).append((o.time, o.speed))
    assert_hits(hits[0], [bar(1) - 0.025, bar(1)], [1.2, TABLE["ff"]])
    assert_hits(hits[1], [bar(2), bar(2) + 0.080], [TABLE["pp"]] * 2)
    # Half-way along the hairpin, in dB: the geometric mean of pp and ff; then the accent.
    half = math.sqrt(TABLE["pp"] * TABLE["ff"]) * 1.25
    assert_hits(hits[2], [bar(3), bar(3) + 0.080], [half, half])
    assert_hits(hits[3], [bar(4) - 0.055, bar(4) - 0.025, bar(4)], [1.2, 1.2, TABLE["ff"]])
    assert c.verdict.errors == ()


def test_a_stretched_ornament_hits_its_targets_as_played():
    text = HEAD + "i 2:1 flam stretch=1.5 dyn=p spacing=40ms grace=ppp\n"
    c = compile_program_full(program_from_text(text))
    hits = [(o.time, o.speed) for o in c.stream.onsets]
    assert c.program.notes[0].stretch == 1.5
    assert_hits(hits, [bar(2) - 0.040, bar(2)], [TABLE["ppp"], TABLE["p"]])


def test_an_ornament_keeps_its_placed_length_so_the_next_note_stays():
    text = HEAD + "i 2:1 flam spacing=40ms dyn=mf\ni + single\n"
    program = program_from_text(text)
    flam, after = program.notes
    assert flam.spec.length_samples == rdp_strokes()["flam"].length_samples
    unsolved = program_from_text(HEAD + "i 2:1 flam\ni + single\n")
    assert after.start == unsolved.notes[1].start


def test_the_design_is_cached_on_disk(tmp_path, monkeypatch):
    monkeypatch.setenv("DRUMC_CACHE_DIR", str(tmp_path / "cache"))
    text = HEAD + "i 2:1 flam spacing=35ms grace=p dyn=mf\n"
    first = program_from_text(text).notes[0].spec
    files = list((tmp_path / "cache" / "ornament").glob("*.json"))
    assert len(files) == 1

    def no_design(*args, **kwargs):
        raise AssertionError("designed again although cached")

    monkeypatch.setattr(ornament, "design", no_design)
    assert program_from_text(text).notes[0].spec == first


def test_a_flam_tighter_than_the_physics_is_an_error_at_the_note_naming_the_range():
    (e,) = error_of(HEAD + "i 1:1 single\ni 2:1 flam spacing=2ms\n")
    assert (e.span.line, e.span.column) == (6, 1)
    assert "spacing=2ms" in e.message and "tighter than the physics allows" in e.message
    lo, hi = (float(x) for x in _range_ms(e.message))
    assert 2 < lo < 25 < hi  # the library's own 25 ms is inside, 2 ms is not


def test_an_unreachable_main_level_is_an_error_at_the_note():
    # vel=127 asks the main hit for 30 rad/s, 25 ms after a soft grace: past the grip.
    (e,) = error_of(HEAD + "i 2:1 flam vel=127\n")
    assert (e.span.line, e.span.column) == (5, 1)
    assert "'flam' with vel=127 cannot be designed" in e.message
    found = re.search(r"out of reach .* the grip can make it ([\d.]+) to ([\d.]+) rad/s", e.message)
    assert found and float(found.group(2)) < 30


def test_ornament_options_on_a_stroke_that_is_not_one():
    (e,) = error_of(HEAD + "i 2:1 single spacing=20ms\n")
    assert "'single' is not an ornament" in e.message and "spacing=20ms" in e.message
    (e,) = error_of(HEAD + "i 2:1 buzz spacing=20ms over=1b\n")
    assert "give spacing= or over=, not both" in e.message
    (e,) = error_of(HEAD + "i 2:1 flam over=1b\n")
    assert "bounces=" in e.message
    (e,) = error_of(HEAD + "i 2:1 buzz bounces=0\n")
    assert "bounces is a whole number" in e.message
    (e,) = error_of(HEAD + "i 2:1 flam grace=loud\n")
    assert "grace must be a dynamic level" in e.message
    (e,) = error_of(HEAD + "i 2:1 flam spacing=20ms reverse\n")
    assert "reversed" in e.message


def test_an_error_at_the_note_from_the_command_line(tmp_path):
    score = tmp_path / "bad.drum"
    score.write_text(HEAD + "i 2:1 flam spacing=2ms\n")
    run = drumc("build", score, "-o", tmp_path / "out")
    assert run.returncode == 2
    assert f"{score}:5:1: error:" in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


KIT = 'orchestra "kit"\ntempo 96\nmeter 4/4\norigin 0.5s\nanchor impact\nsticking auto\n'


def test_dynamics_on_a_kit_hit_at_the_table_speed_for_the_arm_and_drum_that_play(tmp_path):
    score = tmp_path / "kit.drum"
    score.write_text(
        KIT + "i 1:1 single K dyn=f\ni 2:1 single on=tom_hi dyn=f\n"
        "i 3:1 single on=tom_floor dyn=mp\ni 4:1 flam R on=tom_hi dyn=f spacing=30ms\n"
    )
    c = compile_score(score)
    firsts: dict[int, tuple[str, float]] = {}
    for o in c.stream.onsets:
        firsts.setdefault(o.note, (o.drum, o.speed))
    assert firsts[0][0] == "kick" and firsts[0][1] == pytest.approx(TABLE["f"], rel=0.01)
    assert firsts[1][0] == "tom_hi" and firsts[1][1] == pytest.approx(TABLE["f"], rel=0.01)
    assert firsts[2][1] == pytest.approx(TABLE["mp"], rel=0.01)
    flam = [(o.time, o.speed) for o in c.stream.onsets if o.note == 3]
    main = 0.5 + 3 * 4 * 60 / 96
    assert_hits(flam, [main - 0.030, main], [1.2, TABLE["f"]])


def _range_ms(message: str) -> tuple[str, str]:
    found = re.search(r"can come ([\d.]+) ms to ([\d.]+) ms", message)
    assert found, message
    return found.group(1), found.group(2)


def test_solving_a_kit_keeps_drumcs_choice_of_arm(tmp_path):
    score = tmp_path / "auto.drum"
    score.write_text(KIT + "i 1:1 single on=snare dyn=f\ni 1:1.5 single on=snare dyn=p\n")
    c = compile_score(score)
    assert [(n.arm, n.auto) for n in c.program.notes] == [("R", True), ("L", True)]


def test_the_library_ornaments_read_back_from_the_engine():
    strokes = rdp_strokes()
    buzz = ornament.shape(strokes["buzz"])
    assert buzz.main == 1 and buzz.free == (False,) + (True,) * 7
    assert buzz.times == pytest.approx([0.075 + 0.02 * k for k in range(8)], abs=1e-6)
    flam = ornament.shape(strokes["flam"])
    assert (flam.main, flam.free) == (2, (False, False))
    assert flam.speeds == pytest.approx([1.2, 4.6], rel=1e-6)
    assert ornament.shape(strokes["double"]).free == (False, False)
    assert all(ornament.designed(strokes[n]) for n in ("flam", "drag", "double", "buzz"))
    assert not any(ornament.designed(strokes[n]) for n in ("single", "prep", "h2l_f", "pulse"))
