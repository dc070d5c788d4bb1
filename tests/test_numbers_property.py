"""The validation layer as a property: any number in any field of any statement
gives exit 0 or 2 — never an uncaught exception (1), never a hang."""

from __future__ import annotations

import os
import signal
from contextlib import contextmanager

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drumc.cli import main

# Every statement of both languages with a number slot ({N}) in each field.
SCORE_TEMPLATES = [
    "i {N}s single",
    "i 0.5s single stretch={N}",
    "i 0.5s single dur={N}s",
    "i 0.5s single dur={N}b",
    "i 0.5s single range=head..{N}rad",
    "i 0.5s single range={N}rad..{N}rad",
    "i 0.5s single theta0={N}rad",
    "i 0.5s single omega0={N}rad/s",
    "i 0.5s single length={N}smp",
    "i 0.5s single rate={N}Hz",
    "i 0.5s single grip={N}m/s²",
    "i 0.5s single grip=pulse(period={N}s duty={N}% amp={N}m/s²)",
    "i 0.5s single grip=curve(0s {N}, {N}s {N})",
    "i 0.5s single restore=restore(target={N}rad duration={N}s after={N})",
    "i 0.5s single restore=restore(target=0rad duration=0.3s at={N}s)",
    "rest {N}s {N}s angle={N}rad",
    "home {N}rad\ni 0.5s single",
    "origin {N}s\ntempo 60\ni 1:1 single",
    "tempo {N}\ni 1:1 single",
    "tempo 60\ntempo 2:1 60 -> {N} until 3:1\ni 1:1 single",
    "meter {N}/4\ni 1:1 single",
    "meter 4/{N}\ni 1:1 single",
    "tempo 60\ni {N}:1 single",
    "tempo 60\ni 1:{N} single",
    "tempo 60\ni 1:1+1/{N} single",
    "repeat {N} 0.5s every=1s {{\n i 0 single\n}}",
    "repeat 2 0.5s every={N}s {{\n i 0 single\n}}",
    "motif m {{\n i 0 single\n}}\nplay m {N}s stretch={N}",
    "i 0.5s single\ni +{N}s single",
]
ORCHESTRA_TEMPLATES = [
    "stick s length={N}m pivot=0.27m com=0.075m thumb=1cm mass=37.3g\n"
    "stroke x from=single stick=s",
    "stick s length=0.39m pivot={N}m com={N}m thumb={N}cm mass={N}g\nstroke x from=single stick=s",
    "drum d height={N}cm restitution={N}%\nstroke x from=single drum=d",
    "controller c rate={N}Hz counts_per_rev={N} zero={N} max_speed={N}rad/s max_accel={N}rad/s²",
    "stroke x model=sigmoid start={N}rad end={N}rad length={N}smp",
    "stroke x model=oscillator stiffness={N} damping={N} traversal={N}s hits=[{N}s {N}rad]",
    "family f pp..f from=single theta0=[{N}rad, {N}rad, {N}rad, {N}rad, {N}rad]",
]

NUMBERS = st.one_of(
    st.sampled_from(
        ["0", "-0", "1", "-1", "1e999", "-1e999", "1e308", "-1e308", "1e-320", "0.0001", "9" * 400]
    ),
    st.integers(-(10**20), 10**20).map(str),
    st.floats(allow_nan=False, allow_infinity=False, width=64).map(lambda x: f"{x:.17g}"),
    st.builds(lambda a, b: f"{a}/{b}", st.integers(0, 10**6), st.integers(0, 10**6)),
)


@contextmanager
def deadline(seconds: int):
    def expired(signum, frame):
        raise TimeoutError(f"no answer within {seconds} s: a hang")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def run_check(folder, score: str, orchestra: str | None = None) -> int:
    if orchestra is not None:
        (folder / "o.orc").write_text('include "rdp"\n' + orchestra + "\n", encoding="utf-8")
        score = 'orchestra "o.orc"\n' + score + "\ni 0.5s single"
    path = folder / "p.drum"
    path.write_text(score + "\n", encoding="utf-8")
    with deadline(60):
        return main(["check", str(path)])


def fill(template: str, numbers: list[str]) -> str:
    parts = template.split("{N}")
    out = parts[0]
    for i, part in enumerate(parts[1:]):
        out += numbers[i % len(numbers)] + part
    return out.replace("{{", "{").replace("}}", "}")


SETTINGS = settings(
    max_examples=int(os.environ.get("DRUMC_NUMBER_EXAMPLES", 60)),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)


@SETTINGS
@given(st.sampled_from(SCORE_TEMPLATES), st.lists(NUMBERS, min_size=1, max_size=4))
def test_any_number_in_any_score_field_exits_0_or_2(tmp_path_factory, template, numbers):
    folder = tmp_path_factory.mktemp("n")
    assert run_check(folder, fill(template, numbers)) in (0, 2)


@SETTINGS
@given(st.sampled_from(ORCHESTRA_TEMPLATES), st.lists(NUMBERS, min_size=1, max_size=4))
def test_any_number_in_any_orchestra_field_exits_0_or_2(tmp_path_factory, template, numbers):
    folder = tmp_path_factory.mktemp("n")
    assert run_check(folder, "", fill(template, numbers)) in (0, 2)


@pytest.mark.parametrize("template", SCORE_TEMPLATES + ORCHESTRA_TEMPLATES)
@pytest.mark.parametrize("number", ["1e999", "9" * 400, "1e308", "0"])
def test_each_field_survives_the_classic_bad_numbers(tmp_path, template, number):
    if template in ORCHESTRA_TEMPLATES:
        assert run_check(tmp_path, "", fill(template, [number])) in (0, 2)
    else:
        assert run_check(tmp_path, fill(template, [number])) in (0, 2)
