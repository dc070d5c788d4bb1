"""The notation output: MusicXML drum notation, read back with music21 and checked as XML.

Expected values are worked out by hand from the scores below: positions in
quarter-note beats, the written value of each note (to the next note of its
voice, never across a bar line or, off the beat, across the next beat),
display positions of the drum-set legend, the levels a mark, a dyn= or a
vel= asks for.
"""

from __future__ import annotations

import copy
import dataclasses
import sys
import xml.etree.ElementTree as ET
from fractions import Fraction
from pathlib import Path

import pytest

from drumc.frontend import program_from_text
from drumc.render import load_all
from drumc.render.engraving import layout, level_of, quantize, value_at_most
from drumc.render.notation import musicxml
from drumc.render.notation import score as notation_score
from drumc.render.publish import write_all
from drumc.stream import MotorStream

music21 = pytest.importorskip("music21")

sys.path.insert(0, str(Path(__file__).parent))
from cli_run import drumc  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

SNARE = """\
tempo 120
meter 4/4
meter 3:1 3/4
tempo 2:1 90 -> 150 until 3:1
dynamics 1:1 p
i 1:1        single accent
i 1:2        single
i 1:2.5      single
i 1:3        single dyn=f
i 1:3.333333 single
i 1:3.666667 single
i 2:1        single
i 3:1        single vel=40
"""

KIT = """\
orchestra "kit"
tempo 100
i 1:1     tap R on=hihat
i 1:1     single K
i 1:1.5   tap R on=hihat
i 1:2     single L
i 1:2     tap R on=hihat
i 1:3     single R on=tom_hi
i 1:3.5   single L on=tom_floor
i 1:3.96  single L
i 1:4     single R
i 2:1     single R on=crash
i 2:1     single K
"""


def read_back(text: str, tmp_path: Path, name: str = "piece"):
    """Write the notation of ``text`` through the renderer and parse it with music21."""
    program = program_from_text(text, f"{tmp_path / name}.drum")
    stream = MotorStream(name, [0.0, 0.0])
    renderer = load_all()["notation"]
    (path,) = write_all(stream, [renderer], tmp_path, name, {"program": program})
    return path, music21.converter.parse(str(path))


def notes_of(score):
    """(absolute offset, quarter length, display, notehead, grace, voice, chord) of every
    unpitched note, in order."""
    part = score.parts[0]
    found = []
    for el in part.recurse().notes:
        members = el.notes if isinstance(el, music21.percussion.PercussionChord) else [el]
        voice = el.getContextByClass(music21.stream.Voice)
        for n in members:
            found.append(
                (
                    Fraction(el.getOffsetInHierarchy(part)).limit_denominator(48),
                    Fraction(el.quarterLength).limit_denominator(48),
                    f"{n.displayStep}{n.displayOctave}",
                    n.notehead,
                    el.duration.isGrace,
                    str(voice.id) if voice is not None else None,
                    el,
                )
            )
    return found


def at(score, cls) -> list[tuple[Fraction, object]]:
    part = score.parts[0]
    return [
        (Fraction(e.getOffsetInHierarchy(part)).limit_denominator(48), e)
        for e in part.recurse().getElementsByClass(cls)
    ]


def test_positions_snap_to_the_32nd_or_the_sixteenth_triplet_grid():
    assert quantize(0.49) == Fraction(1, 2)
    assert quantize(2.333333) == Fraction(7, 3)
    assert quantize(0.2) == Fraction(1, 6)  # 1/6 is 0.033 away, 1/4 is 0.05
    assert quantize(0.13) == Fraction(1, 8)
    assert quantize(-0.26) == Fraction(-1, 4)
    assert quantize(1.0) == 1


def test_written_values_are_plain_dotted_or_triplet():
    assert value_at_most(Fraction(5, 8)) == Fraction(1, 2)
    assert value_at_most(Fraction(5, 2)) == 2
    assert value_at_most(Fraction(1, 3)) == Fraction(1, 3)
    assert value_at_most(Fraction(3, 4)) == Fraction(3, 4)
    assert value_at_most(Fraction(7, 24)) == Fraction(1, 4)
    assert value_at_most(Fraction(1, 24)) == Fraction(1, 24)


def test_velocity_is_written_as_the_nearest_level():
    from drumc.dynamics import DEFAULT_SPEEDS, velocity_speed

    assert level_of(DEFAULT_SPEEDS[3]) == "mp"
    assert level_of(velocity_speed(40)) == "ppp"  # the default table's ppp is velocity 39
    assert level_of(velocity_speed(94)) == "fff"


def test_snare_score_reads_back_note_for_note(tmp_path):
    path, score = read_back(SNARE, tmp_path)
    found = notes_of(score)
    third = Fraction(1, 3)
    expected = [  # (beat, value)
        (0, 1),
        (1, Fraction(1, 2)),
        (Fraction(3, 2), Fraction(1, 2)),
        (2, third),
        (2 + third, third),
        (2 + 2 * third, third),
        (4, 4),  # to the bar line
        (8, 3),  # bar 3 is in 3/4: a dotted half
    ]
    assert [(f[0], f[1]) for f in found] == expected
    assert {f[2] for f in found} == {"E4"}  # the one line of a one-line staff
    assert not any(f[4] for f in found)
    triplets = [f for f in found if f[6].duration.tuplets]
    assert [f[0] for f in triplets] == [2, 2 + third, 2 + 2 * third]
    assert all(f[6].duration.tuplets[0].numberNotesActual == 3 for f in triplets)
    accented = [f[0] for f in found if any(a.name == "accent" for a in f[6].articulations)]
    assert accented == [0]
    # music21 does not read staff-details back: the one-line staff, from the XML itself.
    assert [e.text for e in ET.parse(path).getroot().iter("staff-lines")] == ["1"]
    clefs = score.parts[0].recurse().getElementsByClass(music21.clef.Clef)
    assert all(isinstance(c, music21.clef.PercussionClef) for c in clefs) and clefs


def test_snare_score_meters_tempi_and_dynamics(tmp_path):
    _, score = read_back(SNARE, tmp_path)
    meters = [(b, ts.ratioString) for b, ts in at(score, music21.meter.TimeSignature)]
    assert meters == [(0, "4/4"), (8, "3/4")]
    tempi = [(b, mm.number) for b, mm in at(score, music21.tempo.MetronomeMark)]
    assert tempi == [(0, 120), (4, 90), (8, 150)]  # the ramp's start and its end
    words = [(b, t.content) for b, t in at(score, music21.expressions.TextExpression)]
    assert (4, "accel.") in words
    levels = [(b, d.value) for b, d in at(score, music21.dynamics.Dynamic)]
    # The mark p; the note's own f; p again at the next note; vel=40 as ppp.
    assert levels == [(0, "p"), (2, "f"), (2 + Fraction(1, 3), "p"), (8, "ppp")]


def test_hairpins_span_the_notes_inside_them(tmp_path):
    _, score = read_back((ROOT / "scores/examples/dynamics.drum").read_text(), tmp_path)
    wedges = list(score.recurse().getElementsByClass(music21.dynamics.DynamicWedge))
    part = score.parts[0]
    spans = [
        (
            type(w).__name__,
            Fraction(w.getFirst().getOffsetInHierarchy(part)),
            Fraction(w.getLast().getOffsetInHierarchy(part)),
        )
        for w in wedges
    ]
    # dynamics 1:1 pp -> f until 5:1 over eighths; 6:1 f -> pp until 8:1 over quarters.
    assert spans == [("Crescendo", 0, Fraction(31, 2)), ("Diminuendo", 20, 27)]
    levels = [(b, d.value) for b, d in at(score, music21.dynamics.Dynamic)]
    assert levels[:3] == [(0, "pp"), (16, "ff"), (18, "mf")]  # the notes' own levels win
    assert (20, "f") in levels


def test_kit_score_has_hands_and_feet_with_sticking(tmp_path):
    _, score = read_back(KIT, tmp_path, "groove")
    found = notes_of(score)
    hands = [(f[0], f[1], f[2], f[3]) for f in found if f[5] == "1" and not f[4]]
    assert hands == [
        (0, Fraction(1, 2), "G5", "x"),  # closed hi-hat
        (Fraction(1, 2), Fraction(1, 2), "G5", "x"),
        (1, 1, "C5", "normal"),  # snare (L) and hi-hat (R) together
        (1, 1, "G5", "x"),
        (2, Fraction(1, 2), "E5", "normal"),  # tom_hi, GM 48
        (Fraction(5, 2), Fraction(1, 2), "A4", "normal"),  # tom_floor, GM 43
        (3, 1, "C5", "normal"),  # the flam's main hit
        (4, 4, "A5", "x"),  # crash
    ]
    feet = [(f[0], f[1], f[2]) for f in found if f[5] == "2"]
    assert feet == [(0, 4, "F4"), (4, 4, "F4")]
    graces = [(f[0], f[2]) for f in found if f[4]]
    assert graces == [(3, "C5")]  # L's hit 0.04 beat early: a grace before R's
    stems = {f[5]: f[6].stemDirection for f in found if not f[4]}
    assert stems == {"1": "up", "2": "down"}
    sticking = [(b, t.content) for b, t in at(score, music21.expressions.TextExpression)]
    assert sticking == [
        (0, "R"),
        (Fraction(1, 2), "R"),
        (1, "L+R"),
        (2, "R"),
        (Fraction(5, 2), "L"),
        (3, "lR"),
        (4, "R"),
    ]


def test_file_is_wellformed_musicxml_with_full_bars(tmp_path):
    path, _ = read_back(KIT, tmp_path, "groove")
    root = ET.parse(path).getroot()
    assert root.tag == "score-partwise" and root.get("version", "").startswith("4")
    part = root.find("part")
    assert part is not None
    divisions = int(part.find("measure/attributes/divisions").text)
    beats = 4  # 4/4 throughout
    for measure in part.findall("measure"):
        per_voice: dict[str, int] = {}
        for note in measure.findall("note"):
            assert (note.find("unpitched") is None) != (note.find("rest") is None)
            if note.find("grace") is not None or note.find("chord") is not None:
                continue
            voice = note.findtext("voice", "1")
            per_voice[voice] = per_voice.get(voice, 0) + int(note.findtext("duration"))
        assert set(per_voice.values()) == {beats * divisions}, measure.get("number")


def test_beams_are_the_ones_music21_makes(tmp_path):
    # The writer beams each rhythm once per meter and copies it to the bars that repeat
    # it; music21's own makeBeams on the same bars is the truth.
    text = "tempo 120\nmeter 4/4\nmeter 3:1 6/8\n" + "".join(
        f"i {bar}:{beat} single\n" for bar in range(1, 5) for beat in (1, 1.5, 1.75, 2, 3.5)
    )
    program = program_from_text(text, str(tmp_path / "b.drum"))
    ours = notation_score(program)
    theirs = copy.deepcopy(ours)
    for measure in theirs.recurse().getElementsByClass("Measure"):
        for voice in measure.voices or [measure]:
            for n in voice.notesAndRests:
                n.beams = music21.beam.Beams()
        measure.makeBeams(inPlace=True)

    def beams(score):
        return [
            [(b.number, b.type, b.direction) for b in n.beams.beamsList]
            for n in score.recurse().notesAndRests
        ]

    assert beams(ours) == beams(theirs)
    assert sum(1 for b in beams(ours) if b) >= 12  # the eighths and sixteenths are beamed


def test_same_score_same_bytes(tmp_path):
    program = program_from_text(SNARE, str(tmp_path / "a.drum"))
    first = musicxml(program)
    assert musicxml(program_from_text(SNARE, str(tmp_path / "a.drum"))) == first
    assert b"<encoding-date>" not in first


def test_free_prelude_is_bars_before_bar_one(tmp_path):
    text = "origin 5s\ntempo 60\nmeter 4/4\ni 1.5s single\ni 1:1 single\n"
    path, score = read_back(text, tmp_path)
    found = notes_of(score)
    # 1.5 s at 60 bpm with bar 1 at 5 s: beat -3.5, in the one prelude bar (-4..0).
    assert [(f[0], f[1]) for f in found] == [(Fraction(1, 2), Fraction(1, 2)), (4, 4)]
    measures = ET.parse(path).getroot().findall("part/measure")
    assert [(m.get("number"), m.get("implicit")) for m in measures] == [
        ("0", "yes"),
        ("1", "no"),
    ]
    words = [t.content for _, t in at(score, music21.expressions.TextExpression)]
    assert words == ["free time"]


def test_free_time_score_is_notated_at_60_bpm(tmp_path):
    _, score = read_back("i 0 single\ni 1.5s single\ni 2.25s single\n", tmp_path)
    found = notes_of(score)
    # On the beat a note may last a dotted quarter; off it, only to the next beat.
    assert [(f[0], f[1]) for f in found] == [
        (0, Fraction(3, 2)),
        (Fraction(3, 2), Fraction(1, 2)),
        (Fraction(9, 4), Fraction(3, 4)),
    ]
    assert [mm.number for _, mm in at(score, music21.tempo.MetronomeMark)] == [60]


def test_library_flam_and_drag_are_graces(tmp_path):
    text = "tempo 60\ni 1:1 flam\ni 1:2 drag\ni 1:3 single\n"
    _, score = read_back(text, tmp_path)
    found = notes_of(score)
    assert [(f[0], f[4]) for f in found] == [
        (0, True),
        (0, False),
        (1, True),
        (1, True),
        (1, False),
        (2, False),
    ]


def test_renderer_needs_the_program(tmp_path):
    from drumc.errors import ParameterError

    renderer = load_all()["notation"]
    with pytest.raises(ParameterError, match="compiled Program"):
        renderer.write(MotorStream("x", [0.0]), str(tmp_path / "x.musicxml"), {})


def test_without_music21_the_notation_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    from drumc.cli import main

    score = tmp_path / "s.drum"
    score.write_text("i 0 single\n")
    monkeypatch.setitem(sys.modules, "music21", None)  # import music21 now fails
    out = tmp_path / "o"
    assert main(["build", str(score), "-o", str(out), "--only", "notation"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "error: the notation output needs music21, which is not installed: "
        "pip install 'drumc[notation]'"
    ]
    assert not out.exists() or not list(out.iterdir())


def test_build_writes_the_kit_notation_and_hashes_it(tmp_path):
    import json

    out = tmp_path / "o"
    result = drumc(
        "build", ROOT / "scores/examples/kit.drum", "-o", out, "--only", "notation,manifest"
    )
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["kit.manifest.json", "kit.musicxml"]
    manifest = json.loads((out / "kit.manifest.json").read_text())
    assert "kit.musicxml" in manifest["outputs"]
    score = music21.converter.parse(str(out / "kit.musicxml"))
    # Every note of the score is a notated note (none of kit.drum's fall on one drum twice).
    assert len([f for f in notes_of(score) if not f[4]]) == 45


def test_a_passage_starts_at_its_first_bar_with_the_tempo_and_level_in_force(tmp_path):
    text = (
        "tempo 90\nmeter 4/4\ndynamics 1:1 pp -> f until 2:1\n"
        "i 1:1 single\ni 1:3 single\ni 3:1 single\ni 3:3 single\n"
    )
    program = program_from_text(text, str(tmp_path / "p.drum"))
    passage = dataclasses.replace(program, notes=program.notes[2:])  # as --from 3:1 leaves it
    drawn = layout(passage)
    assert [b.number for b in drawn.bars] == [3]
    assert [(m.beat, m.kind, m.text or m.bpm) for m in drawn.marks] == [
        (8, "tempo", 90.0),
        (8, "dynamic", "f"),  # the hairpin ended at 2:1: its end level holds
    ]


# Seven hairpins (more than the six numbers MusicXML has for them), some across bars.
HAIRPINS = """\
tempo 100
meter 4/4
meter 4:1 3/4
dynamics 1:1 p -> f until 2:3
dynamics 2:3 f -> p until 3:2
dynamics 3:3 p -> ff until 5:1
dynamics 5:1 ff -> pp until 5:3
dynamics 5:3 pp -> mf until 6:1
dynamics 6:1 mf -> p until 6:2
dynamics 6:2 p -> f until 7:1
dynamics 7:1 f -> p until 7:3
tempo 6:1 80
"""


@pytest.mark.parametrize(
    "source",
    ["alive", "kit", "dynamics", "tempo_ramp", "SNARE", "KIT", "HAIRPINS"],
)
def test_chunked_file_is_the_whole_scores_bytes(source, tmp_path):
    # Written a few bars at a time, the file is byte for byte music21's export of the
    # whole score: headers, meters, divisions, hairpin numbers across chunk edges.
    import io

    from drumc.render.notation import write_musicxml

    if source.isupper():
        text = globals()[source]
        if source == "HAIRPINS":
            text += "".join(f"i {bar}:{beat} single\n" for bar in range(1, 8) for beat in (1, 2, 3))
    else:
        path = ROOT / "scores" / ("alive.drum" if source == "alive" else f"examples/{source}.drum")
        text = path.read_text(encoding="utf-8")
    name = "alive" if source == "alive" else f"examples/{source}"
    program = program_from_text(text, str(ROOT / "scores" / f"{name}.drum"))
    whole = musicxml(program)
    if source == "HAIRPINS":  # eight hairpins, numbered 1..6 and on again
        assert whole.count(b"<wedge ") == 16 and b'<wedge number="6"' in whole
    for bars in (1, 2, 3):
        chunked = io.BytesIO()
        write_musicxml(program, chunked, bars)
        assert chunked.getvalue() == whole, f"{bars} bars a chunk"
