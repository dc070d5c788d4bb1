"""The per-note shortcuts of a large score's compile change nothing a user can see.

Resolve converts a note's stroke and options once per distinct (stroke,
arguments) and a position's offset once per distinct offset; ``records.maker``
builds the per-note dataclasses; ``gc_paused`` freezes what a large stage made.
Each is held here to what the plain construction gives.
"""

import gc
import warnings

import numpy as np
import pytest

from drumc.assemble import Segment
from drumc.errors import DrumcError, ErrorList, SourceWarning
from drumc.lang.parser import parse_score
from drumc.lang.score import RNote, When, resolve_score
from drumc.records import maker
from drumc.sources import FREEZE_ABOVE, gc_paused, gc_release
from drumc.stream import ArraySamples, PieceSamples


def resolve(text, file="memo.drum"):
    return resolve_score(parse_score(text, file))


def errors_of(text):
    with pytest.raises(DrumcError) as info:
        resolve(text)
    error = info.value
    return error.errors if isinstance(error, ErrorList) else [error]


def test_repeated_notes_keep_their_own_spans_and_values():
    line = "i +0.25s single stretch=0.5 range=-0.26..0.2 reverse\n"
    score = resolve(line * 3 + "i +0.25s single stretch=0.7\n")
    notes = score.events
    assert [n.span.line for n in notes] == [1, 2, 3, 4]
    assert [n.stretch for n in notes] == [0.5, 0.5, 0.5, 0.7]
    assert notes[0].range == notes[2].range == (-0.26, 0.2)
    assert notes[1].reverse and not notes[3].reverse
    assert notes[3].range is None
    assert all(n.when == When("after_end", "s", 0.25, top=True) for n in notes)


def test_a_failing_option_is_reported_at_every_note():
    errors = errors_of("i 0s single stretch=0\ni 1s single\ni 2s single stretch=0\n")
    where = sorted((e.span.line, e.span.column) for e in errors)
    assert where == [(1, 13), (3, 13)]
    assert all("stretch" in e.message for e in errors)


def test_an_unknown_stroke_is_reported_at_every_note():
    errors = errors_of("i 0s singel\ni 1s singel\n")
    assert sorted(e.span.line for e in errors) == [1, 2]


def test_the_bare_number_warning_is_given_at_every_note():
    text = "tempo 120\ni 1b single dur=0.5\ni 2b single dur=0.5\ni 3 single\ni 4 single\n"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        resolve(text)
    lines = sorted(str(w.message).split(":")[1] for w in caught if w.category is SourceWarning)
    assert lines == ["2", "3", "4", "5"]


def test_anchor_and_tails_in_force_still_apply_to_a_memoized_note():
    text = "i 0s single\nanchor impact\ni 1s single\ntails ring\ni 2s single\n"
    notes = resolve(text).events
    assert [n.anchor for n in notes] == ["auto", "impact", "impact"]
    assert [n.ring for n in notes] == [False, False, True]


def test_maker_builds_what_the_dataclass_builds():
    make = maker(Segment)
    assert make(3, 9, "note", "single", None, 2) == Segment(3, 9, "note", "single", None, 2)
    note = maker(RNote)(When("abs"), "s", None, 2.0, None, None, True, "start", False, None,
                        None, None, "R", "snare", 0.01)  # fmt: skip
    assert note == RNote(
        When("abs"), "s", None, stretch=2.0, reverse=True, anchor="start", arm="R",
        drum="snare", shift=0.01,
    )  # fmt: skip
    with pytest.raises(TypeError):
        make(3, 9, "note")  # every field, positionally


def test_a_large_pause_is_frozen_and_released():
    gc_release()
    with gc_paused():
        kept = [[i] for i in range(FREEZE_ABOVE + 1000)]
    assert gc.get_freeze_count() >= len(kept)
    gc_release()
    assert gc.get_freeze_count() == 0
    with gc_paused():
        small = [[i] for i in range(100)]
    assert gc.get_freeze_count() == 0 and len(small) == 100


def test_planned_samples_read_as_the_whole_array():
    distinct = 3  # arrays the pieces share
    rng = np.random.default_rng(7)
    shared = [rng.normal(size=40) for _ in range(distinct)]
    values, grips, starts, pos = [], [], [], 0
    for k in range(300):  # held angles and shared arrays, cut at random lengths
        starts.append(pos)
        length = int(rng.integers(1, 40))
        array = shared[k % distinct]
        # A piece reads the first samples of its (shared, whole) array, as a note its phrase's.
        values.append(float(k) if k % 3 == 0 else array)
        grips.append(None if k % 3 == 0 else -array)
        pos += length if k % 3 == 0 or k % 2 else 40
    plan = PieceSamples(np.array(starts), tuple(values), tuple(grips), pos, -np.inf, 0.0)
    bounds = list(zip(starts, [*starts[1:], pos], strict=True))
    whole = np.concatenate(
        [np.full(b - a, v) if isinstance(v, float) else v[: b - a]
         for v, (a, b) in zip(values, bounds, strict=True)]
    )  # fmt: skip
    grip = np.concatenate(
        [
            np.zeros(b - a) if g is None else g[: b - a]
            for g, (a, b) in zip(grips, bounds, strict=True)
        ]
    )
    truth = ArraySamples(whole, grip)
    inside = [starts[1] + 1, starts[4] + 2, starts[200] + 1]  # into an array piece
    windows = [(0, pos), (5, 77), (pos - 3, pos), (40, 41), (13, pos - 9), (500, 3000)]
    for lo, hi in [*windows, *((at, pos) for at in inside), (inside[1], starts[250])]:
        assert np.array_equal(plan.angles(lo, hi), truth.angles(lo, hi))
        assert np.array_equal(plan.grip(lo, hi), truth.grip(lo, hi))
    index = rng.integers(0, pos, size=500)
    assert np.array_equal(plan.take(index), truth.take(index))


def test_a_repeated_line_resolves_as_lark_reads_it_with_its_own_span_and_warnings():
    # The fast path marks a note line that carries nothing with its text, and resolve
    # converts each text once: every copy must equal the note lark's reading resolves.
    lines = [
        'orchestra "kit"',
        "tempo 120",
        "i 1:1 single R dur=0.5",
        "i + single R dur=0.5",
        "i + single R dur=0.5",
        "i + tap L on=snare stretch=0.8",
        "i + tap L on=snare stretch=0.8",
        "i 3:1 single R dur=0.5",
        "i + single R dur=0.5",
        "i + . dur=.",
    ]
    text = "\n".join(lines) + "\n"
    readings = []
    for fast in (True, False):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            score = resolve_score(parse_score(text, "lines.drum", fast=fast))
        # file:line:col: message
        where = sorted(
            tuple(int(x) for x in str(w.message).split(":")[1:3])
            for w in caught
            if w.category is SourceWarning
        )
        readings.append(([(n, n.span) for n in score.events], where))
    assert readings[0] == readings[1]
    notes, where = readings[0]
    assert [span.line for _, span in notes] == list(range(3, 11))
    assert {line for line, _ in where} == {3, 4, 5, 8, 9}  # each dur=0.5 where it is written
