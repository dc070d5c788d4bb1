"""Fuzz: random mutations of the example scores raise only drumc's own errors."""

from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drumc.compiler import compile_program_full
from drumc.errors import DrumcError
from drumc.frontend import parse_orchestra, program_from_text, resolve_orchestra

SCORES = Path(__file__).resolve().parent.parent / "scores"
EXAMPLES = sorted(SCORES.rglob("*.drum"))
TEXTS = [(p, p.read_text(encoding="utf-8")) for p in EXAMPLES]
ORCHESTRAS = sorted(SCORES.rglob("*.orc")) + [SCORES.parent / "orchestra" / "rdp.orc"]
ORC_TEXTS = [(p, p.read_text(encoding="utf-8")) for p in ORCHESTRAS]
TOKENS = [
    " ",
    "\n",
    "+",
    "^+",
    ".",
    "..",
    "=",
    "{",
    "}",
    "(",
    ")",
    "[",
    "]",
    ",",
    "-",
    "/",
    ":",
    ";",
    "//",
    "/*",
    "*/",
    '"',
    "i",
    "rest",
    "play",
    "repeat",
    "motif",
    "tempo",
    "meter",
    "origin",
    "home",
    "0",
    "1",
    "99999999",
    "1e308",
    "3:9",
    "1/0b",
    "0b",
    "-1s",
    "1e6",
    "single",
    "prep",
    "gravity_f",
    "stretch=",
    "dur=",
    "range=",
    "reverse",
    "theta0=",
    "grip=",
    "curve(",
    "pulse(",
    "length=",
    "rate=",
    "rad",
    "deg",
    "ms",
    "smp",
    "b",
    "%",
]


@st.composite
def mutated(draw, texts=TEXTS):
    path, text = draw(st.sampled_from(texts))
    for _ in range(draw(st.integers(1, 4))):
        pos = draw(st.integers(0, len(text)))
        kind = draw(st.sampled_from(["delete", "insert", "replace"]))
        width = draw(st.integers(1, 8))
        piece = draw(st.sampled_from(TOKENS) | st.text(max_size=3))
        if kind == "delete":
            text = text[:pos] + text[pos + width :]
        elif kind == "insert":
            text = text[:pos] + piece + text[pos:]
        else:
            text = text[:pos] + piece + text[pos + width :]
    return path, text


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_scores_raise_only_drumc_errors(case):
    path, text = case
    try:
        program = program_from_text(text, str(path))
    except DrumcError as error:
        assert error.format()
        return
    if len(program.notes) <= 40:
        try:
            compile_program_full(program)
        except DrumcError as error:
            assert error.format()


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated(ORC_TEXTS))
def test_mutated_orchestras_raise_only_drumc_errors(case):
    path, text = case
    try:
        resolve_orchestra(parse_orchestra(text, str(path)))
    except DrumcError as error:
        assert error.format()
