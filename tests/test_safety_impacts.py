"""The safety verdict at impacts, at any controller rate, and re-checked from the files.

Each case here was accepted before (issue: "A stream a real arm can trust")
and broke its own limits; the re-check in ``recheck.py`` reads only the
written files and shares no code with ``drumc.safety``.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_run import drumc
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from recheck import Limits, arm_problems, limits_from_manifest, problems, read

from drumc.compiler import compile_file_full
from drumc.errors import DrumcError
from drumc.frontend import load_orchestra, load_program
from drumc.render import load_all
from drumc.render.publish import write_all
from drumc.resources import data_dir

ROOT = Path(__file__).resolve().parent.parent
SCORES = sorted((ROOT / "scores").rglob("*.drum"))
C = 0.86  # the RDP snare's restitution
HEAD = -math.asin(0.07 / 0.27)


def orchestra(folder: Path, rate: int = 1000, max_accel: float = 5000, min_angle="head") -> None:
    (folder / "arm.orc").write_text(
        'include "rdp.orc"\n'
        f"controller arm rate={rate}Hz counts_per_rev=4096 zero=2048 integer "
        f"min_angle={min_angle} max_angle=1.2rad max_speed=60rad/s max_accel={max_accel}rad/s²\n"
    )


def score(folder: Path, body: str, own_orchestra: bool = True) -> Path:
    head = 'orchestra "arm.orc"\ncontroller arm\n' if own_orchestra else ""
    path = folder / "piece.drum"
    path.write_text(head + body)
    return path


def errors_of(path: Path) -> list[str]:
    with pytest.raises(DrumcError) as caught:
        compile_file_full(path)
    error = caught.value
    return [e.message for e in getattr(error, "errors", [error])]


def built(path: Path, folder: Path):
    """Compile and write the angles, onsets and manifest: what the re-check reads."""
    outputs = load_all()
    compilation = compile_file_full(path)
    chosen = [outputs["angles"], outputs["onsets"], outputs["manifest"]]
    write_all(compilation.stream, chosen, folder, "piece", {}, compilation.program.sources)
    return compilation, read(folder, "piece")


def limits_of(compilation, folder: Path) -> Limits:
    """The limits as the build's manifest states them (checked against the orchestra's)."""
    limits = limits_from_manifest(folder, "piece")
    c = compilation.stream.controller
    assert (limits.rate, limits.max_speed, limits.max_accel) == (c.rate, c.max_speed, c.max_accel)
    return limits


# ---------------------------------------------------------------- 1. impacts


def test_a_reversed_stroke_charges_the_motor_what_the_head_does_not_give(tmp_path):
    orchestra(tmp_path)
    messages = errors_of(
        score(tmp_path, "i 0.5s gravity_f reverse range=head..1.2rad stretch=0.3\n")
    )
    assert len(messages) == 1 and "asks the motor for" in messages[0]
    share = float(messages[0].split("asks the motor for ")[1].split(" ")[0])
    assert 11_000 < share < 14_000  # the independent figure: about 12,800


def test_a_reversed_single_under_a_gentle_controller_is_charged_1_over_c_minus_c(tmp_path):
    # Reversed, the single arrives at c·ω and leaves at ω: the motor adds (1 − c²)·ω.
    orchestra(tmp_path, max_accel=100)
    forward = compile_file_full(score(tmp_path, "i 0.5s single\n"))
    assert forward.verdict.ok  # the head alone reverses a plain bounce
    omega = forward.stream.onsets[0].speed
    messages = errors_of(score(tmp_path, "i 0.5s single reverse\n"))
    share = float(messages[0].split("asks the motor for ")[1].split(" ")[0])
    expected = (1 - C * C) * omega * 1000
    assert share == pytest.approx(expected, rel=0.05)  # secants add ≤ 0.6 · ~40 rad/s²


def test_a_stroke_that_starts_moving_at_an_impact_from_rest_is_charged_the_jump(tmp_path):
    messages = errors_of(
        score(
            tmp_path,
            "rest 0 1s angle=-0.2622rad\ni + single theta0=-0.2622rad omega0=-10rad/s\n",
            own_orchestra=False,
        )
    )
    assert len(messages) == 1 and "asks the motor for" in messages[0]
    share = float(messages[0].split("asks the motor for ")[1].split(" ")[0])
    assert share > 8000  # ~8.6 rad/s out of rest in one tick


def test_a_stroke_starting_on_the_head_moving_into_it_is_an_error(tmp_path):
    messages = errors_of(
        score(tmp_path, "i 0.5s single theta0=head omega0=-10rad/s\n", own_orchestra=False)
    )
    assert any("starts on the drumhead" in m and "moving into it" in m for m in messages)


# ---------------------------------------------------------------- 2. impact speeds


def test_exact_impact_speeds_are_held_to_max_speed(tmp_path):
    path = score(tmp_path, "i 0.5s gravity_f range=head..1.2rad stretch=0.240\n", False)
    messages = errors_of(path)
    assert len(messages) == 1 and "strikes the head at 61.6 rad/s" in messages[0]


def test_the_peak_speed_in_the_verdict_includes_impacts(tmp_path):
    c = compile_file_full(score(tmp_path, "i 0.5s gravity_f range=head..1.2rad stretch=0.3\n", 0))
    fastest = max(max(o.speed, o.rebound) for o in c.stream.onsets)
    assert c.verdict.peak_speed >= fastest > np.abs(np.diff(c.stream.angles)).max() * 1000


# ---------------------------------------------------------------- 3. rates


@pytest.mark.parametrize("rate", [100, 250, 1000, 2000, 10000])
def test_every_output_agrees_at_any_controller_rate(tmp_path, rate):
    orchestra(tmp_path, rate=rate)
    path = score(tmp_path, "i 0.5s single\ni 2s gravity_mf\ni 8s l2h_p stretch=0.7\n")
    compilation, (angles, onsets) = built(path, tmp_path)
    assert compilation.stream.rate == rate
    assert len(angles) == pytest.approx(11.5 * rate, abs=2)
    # The physics does not depend on the rate the stream is sampled at.
    assert onsets[0][0] == pytest.approx(0.5 + 0.1144, abs=1e-3)
    assert problems(angles, onsets, limits_of(compilation, tmp_path)) == []


def test_at_100_hz_the_stream_meets_the_head_where_the_onsets_say(tmp_path):
    orchestra(tmp_path, rate=100)
    compilation, (angles, onsets) = built(score(tmp_path, "i 0s single\n"), tmp_path)
    t, _ = onsets[0]
    assert t == pytest.approx(0.614 - 0.5, abs=2e-3)
    lowest = int(np.argmin(angles))
    assert abs(lowest / 100 - t) <= 0.01  # the lowest sample is next to the impact


def test_the_library_plays_at_2_khz(tmp_path):
    orchestra(tmp_path, rate=2000)
    names = load_orchestra(data_dir("orchestra") / "rdp.orc").strokes
    body = "".join(f"i {6 * k}s {name}\n" for k, name in enumerate(names))
    compilation, (angles, onsets) = built(score(tmp_path, body), tmp_path)
    assert compilation.verdict.ok and compilation.verdict.peak_accel < 5000
    assert problems(angles, onsets, limits_of(compilation, tmp_path)) == []


# ---------------------------------------------------------------- 4. the floor


def test_the_floor_is_the_drums_even_without_a_striking_stroke(tmp_path):
    # The preparation sigmoid never strikes (no floor of its own); reversed and
    # ranged it starts at 0 rad, which a move can reach, then sinks to -0.6 rad
    # through the head: the verdict holds it to the orchestra's drum.
    orchestra(tmp_path, min_angle="-1rad")
    path = score(tmp_path, "i 0.5s prep reverse range=-0.6rad..0rad\n")
    (message,) = errors_of(path)
    assert message.startswith("'prep' drives the stick to -0.6000 rad")
    assert f"below the drumhead at {HEAD:.4f} rad" in message


def test_a_rest_below_the_head_is_refused_in_the_safety_checks_words(tmp_path):
    # No move may end below the head, so the assembler refuses the rest itself.
    orchestra(tmp_path, min_angle="-1rad")
    path = score(tmp_path, "rest 0 1s angle=-0.6rad\nrest + 1s angle=0rad\n")
    (message,) = errors_of(path)
    assert "the rest at 0.000 s holds the stick at -0.600 rad" in message
    assert f"below the drumhead at {HEAD:.4f} rad" in message


def test_the_verdict_names_the_head_of_a_score_of_rests(tmp_path):
    c = compile_file_full(score(tmp_path, "rest 0 1s angle=0.2rad\n", own_orchestra=False))
    assert f"(head {HEAD:.4f})" in c.verdict.summary()


# ---------------------------------------------------------------- 5. axis sign


def test_the_shipped_controller_is_what_the_docs_say(tmp_path):
    c = load_orchestra(data_dir("orchestra") / "rdp.orc").controller()
    assert (c.rate, c.zero, c.direction, c.integer) == (1000, 2048, 1, True)
    assert c.counts_per_rad == pytest.approx(4096 / (2 * math.pi), rel=1e-15)
    assert (c.min_angle, c.max_angle, c.max_speed, c.max_accel) == (HEAD, 1.2, 60, 5000)
    # Through a real build: the stick rests on the head, then waits lifted at 0.1 rad.
    path = score(tmp_path, "i 0.5s gravity_pp\nrest + 1s angle=0.1rad\n", own_orchestra=False)
    outputs = load_all()
    write_all(compile_file_full(path).stream, [outputs["controller"]], tmp_path, "piece", {})
    counts = np.loadtxt(tmp_path / "piece.controller.txt", dtype=int)
    head, lifted = counts.min(), counts[-1]
    assert 2048 + 4096 / (2 * math.pi) * HEAD == pytest.approx(1877.04, abs=0.01)
    assert (head, lifted) == (1878, 2113)  # the head rounds up, to the safe side
    docs = (ROOT / "docs" / "outputs.md").read_text()
    assert f"0.1 rad becomes {lifted}" in docs and f"becomes {head}" in docs
    assert "direction +1" in docs and lifted > 2048  # a lifted stick counts up


# ---------------------------------------------------------------- the re-check


@pytest.mark.parametrize("path", SCORES, ids=lambda p: p.stem)
def test_every_shipped_score_passes_the_independent_recheck(tmp_path, path):
    if load_program(path).kit is not None:  # a kit: every arm from its own files
        run = drumc("build", path, "-o", tmp_path, "--only", "angles,onsets,manifest")
        assert run.returncode == 0, run.stderr
        problems_by_arm = arm_problems(tmp_path, path.stem)
        assert problems_by_arm and all(found == [] for found in problems_by_arm.values())
        return
    compilation, (angles, onsets) = built(path, tmp_path)
    assert problems(angles, onsets, limits_of(compilation, tmp_path)) == []


def test_the_cli_refuses_an_unsafe_stream_with_exit_2_and_writes_nothing(tmp_path):
    path = score(tmp_path, "i 0.5s gravity_f reverse range=head..1.2rad stretch=0.3\n", False)
    run = subprocess.run(
        [sys.executable, "-m", "drumc.cli", "build", str(path), "-o", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert "asks the motor for" in run.stderr
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- the promise, as a property

STROKES = ["single", "gravity_pp", "gravity_f", "l2h_mf", "h2l_p", "constant", "pulse", "prep"]


@st.composite
def pieces(draw):
    rate = draw(st.sampled_from([100, 200, 500, 1000, 2000, 4000, 10000]))
    lines, start = [], 0.2
    for _ in range(draw(st.integers(1, 3))):
        stroke = draw(st.sampled_from(STROKES))
        stretch = draw(st.floats(0.2, 2.0))
        options = f" stretch={stretch:.3f}"
        if draw(st.booleans()):
            options += " reverse"
        if stroke != "prep" and draw(st.booleans()):
            options += f" range=head..{draw(st.floats(0.1, 1.1)):.3f}rad"
        lines.append(f"i {start:.3f}s {stroke}{options}\n")
        start += 5.0 * stretch + 0.5
    return rate, "".join(lines)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(pieces())
def test_whatever_the_verdict_accepts_the_recheck_accepts(tmp_path_factory, piece):
    rate, body = piece
    folder = tmp_path_factory.mktemp("piece")
    orchestra(folder, rate=rate)
    path = score(folder, body)
    try:
        compilation, (angles, onsets) = built(path, folder)
    except DrumcError:
        return  # refused: nothing written, nothing to re-check
    assert problems(angles, onsets, limits_of(compilation, folder)) == []
