"""drumc import: a MIDI drum track → a kit score → build → the MIDI preview gives it back.

The truth for times is mido's own playback clock (iterating a MidiFile yields
each message's delta in seconds under the file's tempo map), for both the
file we import and the preview drumc writes.
"""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import mido
import pytest
from cli_run import drumc
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drumc.compiler import compile_score
from drumc.errors import DrumcError
from drumc.importer import ORIGIN_S, import_midi, schedule
from drumc.importer.grid import BarGrid
from drumc.importer.midifile import read
from drumc.render.midi import MidiOptions, build_midi, kit_notes
from drumc.solve import STEPS_PER_DECADE, rounded

TOLERANCE_S = 1e-3
NOTE_OF = {"kick": 36, "snare": 38, "hihat": 42, "tom_hi": 48, "ride": 51}


def make_midi(path, hits, tempos=((0, 500_000),), meters=((0, 4, 4),), ppq=480, channel=9):
    """A type-1 file: track 0 tempo and meters, track 1 the (tick, note, velocity) hits."""
    midi = mido.MidiFile(type=1, ticks_per_beat=ppq)
    conductor = [(t, 0, mido.MetaMessage("set_tempo", tempo=us)) for t, us in tempos]
    conductor += [
        (t, 1, mido.MetaMessage("time_signature", numerator=n, denominator=d)) for t, n, d in meters
    ]
    notes = []
    for tick, note, velocity in hits:
        notes.append(
            (tick, 1, mido.Message("note_on", channel=channel, note=note, velocity=velocity))
        )
        notes.append((tick + 5, 0, mido.Message("note_off", channel=channel, note=note)))
    for events in (conductor, notes):
        track, now = mido.MidiTrack(), 0
        for tick, _, msg in sorted(events, key=lambda e: (e[0], e[1])):
            track.append(msg.copy(time=tick - now))
            now = tick
        midi.tracks.append(track)
    midi.save(path)
    return path


def played(midi: mido.MidiFile) -> list[tuple[float, int, int]]:
    """(seconds, note, velocity) of every note_on, by mido's playback clock."""
    now, out = 0.0, []
    for msg in midi:
        now += msg.time
        if msg.type == "note_on" and msg.velocity > 0:
            out.append((now, msg.note, msg.velocity))
    return sorted(out)


def round_trip(tmp_path, source):
    out = tmp_path / "piece.drum"
    imported = import_midi(source, out)
    out.write_text(imported.text)
    compilation = compile_score(out)
    kit = compilation.program.kit
    preview = build_midi(compilation.stream, MidiOptions(drum_notes=kit_notes(kit)))
    return imported, played(mido.MidiFile(source)), played(preview)


def assert_same_hits(original, back):
    """Note by note, the k-th hit comes back as the k-th within TOLERANCE_S.  (Paired
    per note: hits of two drums at one tick may come back up to 1 ms apart either way.)"""
    assert len(back) == len(original)
    shifted = [(t - ORIGIN_S, n, v) for t, n, v in back]
    pairs = []
    for note in {n for _, n, _ in original} | {n for _, n, _ in shifted}:
        mine = sorted(h for h in original if h[1] == note)
        theirs = sorted(h for h in shifted if h[1] == note)
        assert len(theirs) == len(mine), f"note {note}"
        pairs += zip(mine, theirs, strict=True)
    for (t0, _, _), (t1, _, _) in pairs:
        assert abs(t1 - t0) < TOLERANCE_S
    # The same velocity order: a louder note in the file is never softer in the preview.
    for a, b in pairs:
        for c, d in pairs:
            if a[2] < c[2]:
                assert b[2] <= d[2]


GROOVE = [
    *[(bar * 1920 + e * 240 + (-1) ** e * 7, 42, 60 + 5 * e) for bar in (0, 1) for e in range(8)],
    *[(bar * 1920 + b * 480 + 3, 38, 110) for bar in range(2) for b in (1, 3)],
    *[(bar * 1920 + b * 480, 36, 100) for bar in range(2) for b in (0, 2)],
]


def test_round_trip_groove_with_tempo_change(tmp_path):
    source = make_midi(
        tmp_path / "groove.mid",
        [(max(0, t), n, v) for t, n, v in GROOVE],
        tempos=((0, 500_000), (1920, 625_000)),
    )
    imported, original, back = round_trip(tmp_path, source)
    assert_same_hits(original, back)
    assert "tempo 2:1 96" in imported.text and "anchor impact" in imported.text


def test_positions_are_exact_ticks():
    grid = BarGrid(_track(ppq=480, meters=((0, 4, 4), (1920, 7, 8))))
    assert grid.position(0) == "1:1"
    assert grid.position(480 + 7) == "1:2+7/480"
    assert grid.position(960 - 3) == "1:3-1/160"
    assert grid.position(1920 + 240 * 6) == "2:7"
    assert grid.position(1920 + 240 * 7 - 1) == "2:7+239/240"  # no beat 8 in 7/8


def test_meter_inside_a_bar_starts_at_the_next_bar_line():
    grid = BarGrid(_track(ppq=480, meters=((0, 4, 4), (1000, 3, 4))))
    assert grid.meter_lines() == ["meter 1:1 4/4", "meter 2:1 3/4"]
    assert "inside bar 1" in grid.warnings[0]


def _track(ppq, meters):
    from drumc.importer.midifile import DrumTrack, Meter, Tempo

    return DrumTrack(
        "x.mid", ppq, (), (Tempo(0, 500_000),), tuple(Meter(*m) for m in meters), frozenset()
    )


def test_seconds_are_the_exact_tempo_integral(tmp_path):
    source = make_midi(tmp_path / "t.mid", [(0, 36, 90)], tempos=((0, 500_000), (960, 1_000_000)))
    track = read(source, 9)
    assert track.seconds(960) == Fraction(1)
    assert track.seconds(960 + 480) == Fraction(2)


@settings(
    max_examples=6,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    # At most two hand drums: three at one tick would be a hit no arm plays (an error).
    voices=st.lists(st.sampled_from(sorted(NOTE_OF)), min_size=1, max_size=3, unique=True).filter(
        lambda voices: sum(v != "kick" for v in voices) <= 2
    ),
    slots=st.lists(
        st.tuples(st.integers(0, 15), st.integers(-20, 20), st.integers(1, 127)),
        min_size=1,
        max_size=8,
    ),
    bpm=st.sampled_from([90, 120, 140]),
    change=st.sampled_from([None, 100, 75]),
)
def test_round_trip_property(tmp_path, voices, slots, bpm, change):
    """Generated tracks: a few voices on an eighth-note grid with microtiming, random
    velocities, sometimes a tempo change; every hit comes back within 1 ms."""
    hits, used = [], set()
    for k, (slot, offset, velocity) in enumerate(slots):
        voice = voices[k % len(voices)]
        key = (slot, voice)
        if key in used:
            continue
        used.add(key)
        hits.append((max(0, slot * 480 + offset), NOTE_OF[voice], velocity))
    tempos = [(0, round(60e6 / bpm))] + ([(3840, round(60e6 / change))] if change else [])
    source = make_midi(tmp_path / "gen.mid", hits, tempos=tempos)
    _, original, back = round_trip(tmp_path, source)
    assert_same_hits(original, back)


# ----------------------------------------------------------------- shared strokes
def _fewest_levels(lows, highs):
    """The fewest points meeting every interval [low, high], by trying every subset of
    the candidate points (each interval's right end on the solver's grid, as levels uses)."""
    candidates = sorted(
        {
            math.floor(h + 1e-9) if math.floor(h + 1e-9) >= lo else h
            for lo, h in zip(lows, highs, strict=True)
        }
    )
    for size in range(1, len(candidates) + 1):
        for points in itertools.combinations(candidates, size):
            if all(
                any(lo - 1e-9 <= p <= h + 1e-9 for p in points)
                for lo, h in zip(lows, highs, strict=True)
            ):
                return size
    raise AssertionError("no cover")


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0.5, 30.0), st.floats(schedule.S_MIN, 1.0)), min_size=1, max_size=7
    )
)
def test_levels_cover_every_hit_with_the_fewest_solved_strokes(hits):
    speeds, bounds = [v for v, _ in hits], [b for _, b in hits]
    stretches = schedule.levels(speeds, bounds)
    per = STEPS_PER_DECADE
    for b, s in zip(bounds, stretches, strict=True):
        assert s <= b  # never squeezed less than its gaps and reach allow
        assert s >= max(schedule.S_MIN, b / schedule.SLACK) - 2e-6  # nor much more
    # Hits share a solved stroke exactly when they share the solver's step of u = v·s.
    shared = {rounded(v * s) for v, s in zip(speeds, stretches, strict=True)}
    lows = [per * math.log10(v * max(schedule.S_MIN, b / schedule.SLACK)) for v, b in hits]
    highs = [per * math.log10(v * b) for v, b in hits]
    assert len(shared) == _fewest_levels(lows, highs)


# ----------------------------------------------------------------- bad input, CLI


def test_cli_writes_the_score(tmp_path):
    source = make_midi(tmp_path / "g.mid", [(0, 36, 100), (480, 38, 90)])
    result = drumc("import", source, "-o", tmp_path / "g.drum")
    assert result.returncode == 0, result.stderr
    assert "i 1:2 hit" in (tmp_path / "g.drum").read_text()


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: p.write_bytes(b"not a midi file at all"), "not a MIDI file"),
        (lambda p: make_midi(p, [(0, 38, 90)], channel=0), "no percussion"),
        (lambda p: make_midi(p, [(0, 38, 90), (960, 54, 90)]), "track 1, tick 960"),
    ],
)
def test_bad_midi_is_an_error_and_writes_nothing(tmp_path, make, message):
    source = tmp_path / "in.mid"
    make(source)
    result = drumc("import", source, "-o", tmp_path / "out.drum")
    assert result.returncode == 2
    assert message in result.stderr and "Traceback" not in result.stderr
    assert str(source) in result.stderr
    assert not (tmp_path / "out.drum").exists()


@pytest.mark.parametrize(
    "table, message",
    [
        ('[notes]\n36 = "kick"\n200 = "snare"\n', "map.toml:3:1: error: unknown note '200'"),
        ('[notes]\n36 = "kik"\n', "map.toml:2:1: error: note 36: unknown drum 'kik'"),
    ],
)
def test_bad_map_is_an_error(tmp_path, table, message):
    (tmp_path / "map.toml").write_text(table)
    source = make_midi(tmp_path / "in.mid", [(0, 36, 90)])
    result = drumc("import", source, "-o", tmp_path / "o.drum", "--map", tmp_path / "map.toml")
    assert result.returncode == 2
    assert message in result.stderr
    assert not (tmp_path / "o.drum").exists()


def test_a_map_names_its_channel(tmp_path):
    (tmp_path / "map.toml").write_text('channel = 1\n[notes]\n60 = "snare"\n')
    source = make_midi(tmp_path / "in.mid", [(0, 60, 90), (480, 60, 80)], channel=0)
    imported = import_midi(source, tmp_path / "o.drum", tmp_path / "map.toml")
    assert imported.text.count("on=snare") == 2


def test_a_hit_no_arm_reaches_in_time_names_its_position(tmp_path):
    # Three kicks 20 ms apart: the pedal is the only arm over the kick.
    source = make_midi(tmp_path / "in.mid", [(960, 36, 90), (970, 36, 90), (980, 36, 90)])
    with pytest.raises(DrumcError) as caught:
        import_midi(source, tmp_path / "o.drum")
    text = caught.value.format()
    assert "track 1, tick 970 (1:3+1/48)" in text
    assert "no arm reaches 'kick' in time" in text and "K struck 'kick'" in text


def test_a_hand_is_kept_free_for_the_drum_only_it_reaches(tmp_path):
    # A hi-hat (both hands) and, a tick later, the ride (the right hand only): the
    # hi-hat goes to the left hand, whichever the hands' order.
    source = make_midi(tmp_path / "in.mid", [(0, 42, 80), (1, 51, 80)])
    imported, original, back = round_trip(tmp_path, source)
    assert [(s.arm, h.note) for s, h in zip(imported.stuck, imported.hits, strict=True)] == [
        ("L", 42),
        ("R", 51),
    ]
    assert_same_hits(original, back)


def test_a_second_import_reads_the_reach_it_stored(tmp_path, monkeypatch):
    """Each arm and drum's reach (a search of simulated drops) is stored in the cache: the
    same file imported again finds it there and simulates nothing, with the same score."""
    monkeypatch.setenv("DRUMC_CACHE_DIR", str(tmp_path / "cache"))
    hits = [(0, 36, 100), (240, 42, 80), (480, 38, 110), (720, 42, 70), (960, 48, 90)]
    source = make_midi(tmp_path / "g.mid", hits)
    first = import_midi(source, tmp_path / "g.drum")
    stored = sorted((tmp_path / "cache" / "reach").glob("*.json"))
    assert len(stored) == len(
        {
            (a, d)
            for d in ("kick", "hihat", "snare", "tom_hi")
            for a in first.orchestra.kit.reaching(d)
        }
    )

    def simulated(*args):
        raise AssertionError("the reach was simulated again")

    monkeypatch.setattr(schedule, "_highest_landing", simulated)
    assert import_midi(source, tmp_path / "g.drum").text == first.text
    stored[0].write_text("[1.0]")  # damaged: that one is searched again
    with pytest.raises(AssertionError, match="simulated again"):
        import_midi(source, tmp_path / "g.drum")
