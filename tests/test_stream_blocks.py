"""A stream read in blocks: the blocks are the stream, and the envelope is checked across
their edges exactly as on the whole array."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from synthetic import FLOOR

from drumc.assemble import Assembly, Segment
from drumc.compiler import compile_file_full
from drumc.controller import Controller
from drumc.errors import Span
from drumc.safety import check
from drumc.stream import MotorStream, Onset, Onsets

ROOT = Path(__file__).resolve().parent.parent
WHOLE = 10**9  # a block larger than any stream here: the whole array at once
SIZES = (1, 2, 3, 5, 64, 1000)


def span(line):
    return Span("t.drum", line, 1)


def figures(verdict):
    return (
        verdict.lowest,
        verdict.highest,
        verdict.peak_speed,
        verdict.peak_accel,
        verdict.peak_impact_accel,
        [(e.message, e.span) for e in verdict.errors],
    )


def spiked(k, delta=0.01, n=200):
    """A still stick with one sample lifted by ``delta`` rad at sample ``k``: two speed steps
    of delta·rate and second differences delta·rate² (at k ± 1) and 2·delta·rate² (at k)."""
    angles = np.zeros(n)
    angles[k] = delta
    stream = MotorStream("t", angles, (), (), Controller())
    return Assembly(stream, (Segment(0, n, "note", "spike", span(4), 0),), FLOOR)


@pytest.mark.parametrize("k", [62, 63, 64, 65, 66])
def test_an_acceleration_spike_straddling_a_block_edge_is_caught(k):
    whole = check(spiked(k), block=WHOLE)
    (error,) = whole.errors
    # 2 · 0.01 rad · (1000 Hz)² at the sample itself; 10 rad/s is within max_speed.
    assert (
        "accelerates at 20000 rad/s²" in error.message and f"at {k / 1000:.3f} s" in error.message
    )
    assert whole.peak_accel == pytest.approx(20000.0) and whole.peak_speed == pytest.approx(10.0)
    edged = check(spiked(k), block=64)  # the stencil at k spans samples k - 1 .. k + 1
    assert figures(edged) == figures(whole)


def test_a_jump_at_a_block_edge_is_one_jump_not_an_acceleration():
    angles = np.concatenate([np.zeros(64), np.full(64, 0.5)])
    segments = (Segment(0, 64, "note", "a", span(2), 0), Segment(64, 128, "note", "b", span(3), 1))
    assembly = Assembly(MotorStream("t", angles, (), (), Controller()), segments, FLOOR)
    for block in (64, 63, 65, WHOLE):
        (error,) = check(assembly, block=block).errors
        assert error.span.line == 3 and "jumps by 0.5000 rad" in error.message


def random_assembly(seed: int, n: int = 600) -> Assembly:
    """A stream breaking every rule somewhere: a random walk with spikes, dips below the
    head and past the joint limits, random segments and random impacts on the head."""
    rng = np.random.default_rng(seed)
    angles = np.cumsum(rng.normal(0, 0.004, n)) + 0.2
    for i in rng.integers(1, n - 1, 8):
        angles[i] += rng.choice([-0.6, 0.03, 0.08, 1.2])
    cuts = np.unique(np.concatenate([[0], rng.integers(1, n, 6)]))
    stops = np.append(cuts[1:], n)
    kinds = ("note", "prep", "hold")
    segments = tuple(
        Segment(int(a), int(b), kinds[i % 3], f"s{i}", span(i + 2), i // 3)
        for i, (a, b) in enumerate(zip(cuts, stops, strict=True))
    )
    times = np.sort(rng.uniform(0, n / 1000, 12))
    onsets = [
        Onset(
            float(t),
            float(rng.uniform(1, 80)),
            i % 4,
            f"s{i % 4}",
            span(i % 4 + 2),
            float(rng.uniform(0, 70)),
            0.86,
        )
        for i, t in enumerate(times)
    ]
    stream = MotorStream("t", angles, onsets, (), Controller(), head=FLOOR)
    return Assembly(stream, segments, FLOOR)


@pytest.mark.parametrize("seed", range(6))
def test_chunked_and_whole_verdicts_agree_on_broken_streams(seed):
    assembly = random_assembly(seed)
    whole = check(assembly, block=WHOLE)
    assert whole.errors  # the stream breaks the rules: the comparison is not of empty lists
    for block in SIZES:
        assert figures(check(assembly, block=block)) == figures(whole), block


def test_chunked_and_whole_verdicts_agree_on_a_real_score():
    assembly = compile_file_full(ROOT / "scores" / "examples" / "tour.drum").assembly
    whole = check(assembly, block=WHOLE)
    assert whole.ok and len(assembly.stream.onsets) > 50
    for block in (7, 1000, 4096):
        assert figures(check(assembly, block=block)) == figures(whole)
        assert check(assembly, block=block).summary() == whole.summary()


def test_the_blocks_of_an_assembled_stream_are_its_samples():
    stream = compile_file_full(ROOT / "scores" / "examples" / "rests.drum").stream
    angles, grip = stream.angles, stream.grip
    assert len(angles) == stream.length > 3000
    for size in (1000, 4097):
        blocks = list(stream.blocks(size))
        assert [b.start for b in blocks] == list(range(0, stream.length, size))
        np.testing.assert_array_equal(np.concatenate([b.angles for b in blocks]), angles)
        np.testing.assert_array_equal(np.concatenate([b.grip for b in blocks]), grip)
        np.testing.assert_array_equal(np.concatenate([b.times for b in blocks]), stream.times)
    index = np.random.default_rng(0).integers(0, stream.length, 500)
    np.testing.assert_array_equal(stream.samples.take(index), angles[index])
    assert angles.min() >= stream.head  # round-off below the head is lifted when read


def test_onset_columns_read_as_onsets():
    onsets = [
        Onset(0.5, 3.0, 0, "a", span(2), 2.5, 0.86),
        Onset(0.7, 2.0, 1, "b", span(3), None, 1.0),
    ]
    table = Onsets.of(onsets)
    assert list(table) == onsets and table == onsets and len(table) == 2
    assert table[1].rebound is None and table[0].span == span(2)
    assert list(table[1:]) == onsets[1:] and table.times.tolist() == [0.5, 0.7]


@pytest.mark.parametrize("size", [1, 2, 3, 7, 1000])
def test_channel_blocks_are_slices_of_the_whole_channels(size):
    from drumc.render.channels import channel_blocks, channels

    stream = compile_file_full(ROOT / "scores" / "examples" / "tour.drum").stream
    stream = MotorStream(
        "t",
        stream.angles[:6000],
        stream.onsets.select(stream.onsets.times < 6.0),
        [m for m in stream.markers if m.time < 6.0],
        stream.controller,
        grip=stream.grip[:6000],
        head=stream.head,
    )
    whole = channels(stream)
    assert whole.impact.sum() > 20  # many pieces, so many block edges fall next to impacts
    blocks = list(channel_blocks(stream, size))
    for name in ("time", "angle", "written", "velocity", "accel", "impact", "note", "grip"):
        joined = np.concatenate([getattr(b, name) for b in blocks])
        np.testing.assert_array_equal(joined, getattr(whole, name), err_msg=name)
