"""The 40 PAS rudiments (scores/rudiments/pas40.drum) played by the kit's two hands.

The table below is written from the Percussive Arts Society's sheet, not from
the motif file: per rudiment its number, motif name and the sticking of the
figure.  A token is one written note: ``R``/``L`` a stroke of that hand,
``>`` an accent, a lowercase prefix its grace notes on the other hand (``l``
a flam's grace, ``ll`` a drag's two), ``z`` a buzz (a multiple-bounce
stroke).  The example score plays every figure twice; the checks read back
what the build wrote: ``NAME.onsets.csv`` (time, arm and note of every
impact) and the MIDI file (velocities, with mido).
"""

from __future__ import annotations

import csv
import re
import sys
from collections import defaultdict
from pathlib import Path

import mido
import pytest

from drumc.errors import DrumcError
from drumc.frontend import program_from_text
from drumc.lang.resolve import find_orchestra, load_orchestra

sys.path.insert(0, str(Path(__file__).parent))
from cli_run import drumc  # noqa: E402
from recheck import arm_problems  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
LIBRARY = ROOT / "scores" / "rudiments" / "pas40.drum"
EXAMPLE = ROOT / "scores" / "examples" / "rudiments.drum"
KIT = load_orchestra(find_orchestra("kit", None))

PAS = [
    (1, "single_stroke_roll", "R L R L R L R L"),
    (2, "single_stroke_four", "R L R L> L R L R>"),
    (3, "single_stroke_seven", "R L R L R L R> L R L R L R L>"),
    (4, "multiple_bounce_roll", "zR zL zR zL zR zL zR zL"),
    (5, "triple_stroke_roll", "R R R L L L R R R L L L"),
    (6, "double_stroke_open_roll", "R R L L R R L L"),
    (7, "five_stroke_roll", "R R L L R> L L R R L>"),
    (8, "six_stroke_roll", "R> L L R R L>"),
    (9, "seven_stroke_roll", "L L R R L L R> R R L L R R L>"),
    (10, "nine_stroke_roll", "R R L L R R L L R> L L R R L L R R L>"),
    (11, "ten_stroke_roll", "R R L L R R L L R> L>"),
    (12, "eleven_stroke_roll", "R R L L R R L L R R L> L L R R L L R R L L R>"),
    (13, "thirteen_stroke_roll", "R R L L R R L L R R L L R> L L R R L L R R L L R R L>"),
    (
        14,
        "fifteen_stroke_roll",
        "R R L L R R L L R R L L R R L> L L R R L L R R L L R R L L R>",
    ),
    (
        15,
        "seventeen_stroke_roll",
        "R R L L R R L L R R L L R R L L R> L L R R L L R R L L R R L L R R L>",
    ),
    (16, "single_paradiddle", "R> L R R L> R L L"),
    (17, "double_paradiddle", "R> L R L R R L> R L R L L"),
    (18, "triple_paradiddle", "R> L R L R L R R L> R L R L R L L"),
    (19, "single_paradiddle_diddle", "R> L R R L L R> L R R L L"),
    (20, "flam", "lR rL"),
    (21, "flam_accent", "lR> L R rL> R L"),
    (22, "flam_tap", "lR> R rL> L lR> R rL> L"),
    (23, "flamacue", "lR L> R L lR"),
    (24, "flam_paradiddle", "lR> L R R rL> R L L"),
    (25, "single_flammed_mill", "lR> R L R rL> L R L"),
    (26, "flam_paradiddle_diddle", "lR> L R R L L rL> R L L R R"),
    (27, "pataflafla", "lR L R rL lR L R rL"),
    (28, "swiss_army_triplet", "lR> R L lR> R L"),
    (29, "inverted_flam_tap", "lR> L rL> R lR> L rL> R"),
    (30, "flam_drag", "lR> L L R rL> R R L"),
    (31, "drag", "llR rrL"),
    (32, "single_drag_tap", "llR L> rrL R>"),
    (33, "double_drag_tap", "llR llR L> rrL rrL R>"),
    (34, "lesson_25", "llR L R> rrL R L>"),
    (35, "single_dragadiddle", "R> R L R R L> L R L L"),
    (36, "drag_paradiddle_1", "R> llR L R R L> rrL R L L"),
    (37, "drag_paradiddle_2", "R> llR> llR L R R L> rrL> rrL R L L"),
    (38, "single_ratamacue", "llR L R L> rrL R L R>"),
    (39, "double_ratamacue", "llR llR L R L> rrL rrL R L R>"),
    (40, "triple_ratamacue", "llR llR llR L R L> rrL rrL rrL R L R>"),
]
PLAYS = 2  # the example plays every figure twice in a row
FLAM_LEAD_S, DRAG_LEADS_S = 0.025, (0.055, 0.025)
# The kit's stroke for each kind of written note (kit.orc: tap, drag_grace; rdp: buzz).
STROKES = {"main": "tap", "flam": "tap", "drag": "drag_grace", "buzz": "buzz"}


def expected_notes(sticking: str) -> list[tuple[str, str, bool]]:
    """(arm, kind, accent) per note in time order; kind main, flam, drag or buzz."""
    notes = []
    for token in sticking.split():
        match = re.fullmatch(r"(z?)([lr]{0,2})([RL])(>?)", token)
        assert match, token
        buzz, grace, hand, accent = match.groups()
        if grace:
            assert grace.upper() == ({"R": "L", "L": "R"}[hand] * len(grace))
            notes.append((grace[0].upper(), "flam" if len(grace) == 1 else "drag", False))
        notes.append((hand, "buzz" if buzz else "main", bool(accent)))
    return notes


def motif_lines() -> dict[str, range]:
    """Each motif's lines in the library: the onsets' ``line`` column points there."""
    spans, name, first = {}, None, 0
    for number, line in enumerate(LIBRARY.read_text(encoding="utf-8").splitlines(), 1):
        opening = re.match(r"motif (\w+) \{", line)
        if opening:
            name, first = opening[1], number
        elif line.startswith("}") and name is not None:
            spans[name] = range(first, number + 1)
            name = None
    return spans


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, list[dict]]:
    """The example built once; per motif, its notes in time order, each with its impacts."""
    out = tmp_path_factory.mktemp("rudiments")
    run = drumc("build", EXAMPLE, "-o", out, "--only", "angles,onsets,midi,manifest")
    assert run.returncode == 0, run.stderr
    assert arm_problems(out, "rudiments") == {"R": [], "L": [], "K": []}
    velocities = midi_velocities(out / "rudiments.mid")
    with open(out / "rudiments.onsets.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    by_note: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        time = float(row["time_s"])
        row["velocity"] = velocities[round(time * 1000)]
        by_note[row["note"]].append(row)
    spans = motif_lines()
    motifs: dict[str, list[dict]] = defaultdict(list)
    for impacts in by_note.values():
        line = int(impacts[0]["line"])
        name = next(n for n, span in spans.items() if line in span)
        motifs[name].append({"impacts": impacts, "time": float(impacts[0]["time_s"])})
    for notes in motifs.values():
        notes.sort(key=lambda n: n["time"])
    return motifs


def midi_velocities(path: Path) -> dict[int, int]:
    """Velocity of every note-on by its time in whole ms (the hits are ≥ 25 ms apart)."""
    found: dict[int, int] = {}
    seconds = 0.0
    for message in mido.MidiFile(path):  # all tracks merged, delta times in seconds
        seconds += message.time
        if message.type == "note_on" and message.velocity > 0:
            for key in (round(seconds * 1000) + d for d in (-1, 0, 1)):
                found[key] = message.velocity
    return found


def test_the_library_holds_the_40_rudiments_numbered_as_on_the_sheet():
    text = LIBRARY.read_text(encoding="utf-8")
    assert re.findall(r"^motif (\w+) \{", text, re.M) == [name for _, name, _ in PAS]
    assert [int(n) for n in re.findall(r"^; (\d+)\. ", text, re.M)] == list(range(1, 41))
    program = program_from_text('include "rudiments/pas40"\n', str(EXAMPLE), KIT)
    assert not program.notes  # a library plays nothing by itself


@pytest.mark.parametrize("tempo", [140])
def test_every_rudiment_is_safe_up_to_the_fastest_stated_tempo(tmp_path, tempo):
    """REFERENCE §7.3 states the rudiments play safely from 60 to 140 bpm: the whole
    example at the top of that range, re-checked from its files."""
    text = EXAMPLE.read_text(encoding="utf-8")
    assert "\ntempo 60 " in text
    score = tmp_path / "fast.drum"
    score.write_text(text.replace("\ntempo 60 ", f"\ntempo {tempo} ", 1), encoding="utf-8")
    out = tmp_path / "out"
    run = drumc("build", score, "-o", out, "--only", "angles,onsets,manifest")
    assert run.returncode == 0, run.stderr
    assert arm_problems(out, "fast") == {"R": [], "L": [], "K": []}


@pytest.mark.parametrize("number, name, sticking", PAS, ids=[n for _, n, _ in PAS])
def test_sticking_and_stroke_count_follow_the_sheet(built, number, name, sticking):
    notes = built[name]
    expected = expected_notes(sticking) * PLAYS
    played = [(n["impacts"][0]["arm"], n["impacts"][0]["stroke"]) for n in notes]
    assert played == [(a, STROKES[k]) for a, k, _ in expected]
    hits = [len(n["impacts"]) for n in notes]
    for count, (_, k, _) in zip(hits, expected, strict=True):
        assert count == {"main": 1, "flam": 1, "drag": 2}.get(k, count)
        if k == "buzz":
            assert count >= 4  # a multiple-bounce stroke


@pytest.mark.parametrize("number, name, sticking", PAS, ids=[n for _, n, _ in PAS])
def test_accents_are_louder_in_the_midi_file(built, number, name, sticking):
    expected = expected_notes(sticking) * PLAYS
    mains = [
        (n["impacts"][0]["velocity"], accent)
        for n, (_, k, accent) in zip(built[name], expected, strict=True)
        if k in ("main", "buzz")
    ]
    loud = [v for v, accent in mains if accent]
    soft = [v for v, accent in mains if not accent]
    if loud and soft:
        assert min(loud) > max(soft)
    elif not loud:  # no accent: an even figure
        assert max(soft) - min(soft) <= 2


@pytest.mark.parametrize(
    "number, name, sticking", [p for p in PAS if re.search(r"\b[lr]", p[2])], ids=lambda p: p
)
def test_flams_and_drags_are_played_by_two_hands(built, number, name, sticking):
    notes = built[name]
    expected = expected_notes(sticking) * PLAYS
    for i, (_, k, _) in enumerate(expected):
        if k not in ("flam", "drag"):
            continue
        grace, main = notes[i], notes[i + 1]
        assert expected[i + 1][1] == "main"
        assert grace["impacts"][0]["arm"] != main["impacts"][0]["arm"]
        times = [float(hit["time_s"]) for hit in grace["impacts"]]
        leads = FLAM_LEAD_S if k == "flam" else DRAG_LEADS_S
        for time, lead in zip(times, [leads] if k == "flam" else leads, strict=True):
            assert main["time"] - time == pytest.approx(lead, abs=0.005)
        main_velocity = main["impacts"][0]["velocity"]
        assert all(hit["velocity"] < main_velocity for hit in grace["impacts"])


def test_shift_moves_a_note_in_clock_time():
    text = "tempo 120\ni 1:2 tap R\ni 1:2 tap L shift=-25ms\ni 1:3 tap R shift=10smp\n"
    starts = sorted(n.start for n in program_from_text(text, "s.drum", KIT).notes)
    assert starts == pytest.approx([0.475, 0.5, 1.01])


@pytest.mark.parametrize(
    "option, message",
    [
        ("shift=1b", "shift is a time in s, ms or smp"),
        ("shift=2s", "shift must be within ±1000 ms"),
        ("shift=L", "shift is a time in s, ms or smp"),
    ],
)
def test_bad_shift_is_an_error_at_the_note(option, message):
    with pytest.raises(DrumcError) as info:
        program_from_text(f"i 1s tap R {option}\n", "s.drum", KIT)
    assert info.value.message.startswith(message)
    assert (info.value.span.line, info.value.span.column) == (1, 12)


def test_an_included_library_keeps_its_own_anchor(tmp_path):
    (tmp_path / "lib.drum").write_text("anchor start\nmotif hit {\n  i 0 tap R\n}\n")
    score = tmp_path / "s.drum"
    score.write_text('include "lib"\ntempo 60\norigin 1s\nplay hit 1:1\ni 1:2 tap R\n')
    program = program_from_text(score.read_text(), str(score), KIT)
    # The library's motif keeps `anchor start`; the score's own note keeps the default
    # (auto: at its impact, in bars and beats).
    assert [n.anchor for n in program.notes] == ["start", "impact"]
    assert str(tmp_path / "lib.drum") in program.sources


@pytest.mark.parametrize(
    "files, message",
    [
        ({"s.drum": 'include "nowhere"\n'}, "s.drum:1:1: error: cannot find score file 'nowhere'"),
        (
            {"s.drum": 'include "a"\n', "a.drum": 'include "b"\n', "b.drum": 'include "a"\n'},
            "b.drum:1:1: error: include cycle: a.drum -> b.drum -> a.drum",
        ),
        (
            {"s.drum": 'include "a"\n', "a.drum": "motif m {\n  i 0 tap R\n}\ntempo 90\n"},
            "a.drum:4:1: error: an included score holds only motif, anchor, orchestra "
            "and include lines",
        ),
        (
            {"s.drum": 'include "a"\n', "a.drum": "motif m {\n  i 0 tap arm=Q\n}\n"},
            "a.drum:2:15: error: unknown arm 'Q'",
        ),
    ],
)
def test_bad_includes_exit_2_naming_the_file_and_line(tmp_path, files, message):
    for name, text in files.items():
        (tmp_path / name).write_text(('orchestra "kit"\n' if name == "s.drum" else "") + text)
    out = tmp_path / "out"
    run = drumc("build", tmp_path / "s.drum", "-o", out)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert message.replace("s.drum:1:", "s.drum:2:") in run.stderr
    assert not out.exists() or not any(out.iterdir())


def test_the_library_checks_alone_and_a_broken_one_does_not(tmp_path):
    done = drumc("check", ROOT / "scores" / "rudiments" / "pas40.drum")
    assert done.returncode == 0, done.stderr
    assert "a library of 40 motifs" in done.stdout
    broken = tmp_path / "lib.drum"
    broken.write_text('orchestra "kit"\nmotif m {\n  i 0 nosuch R\n}\n')
    run = drumc("check", broken)
    assert run.returncode == 2 and "lib.drum:3:7: error: unknown stroke 'nosuch'" in run.stderr
