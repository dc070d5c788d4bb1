"""The parser's fast path (drumc.lang.fastpath) against lark, the grammar's own reading.

Trees compare equal without their spans (ast nodes leave spans out of
equality), so every span is compared as well, field by field.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drumc.errors import SourceError
from drumc.lang import ast, fastpath
from drumc.lang.parser import parse_score

ROOT = Path(__file__).resolve().parent.parent
SCORES = sorted(ROOT.glob("scores/**/*.drum"))


def spans(node, path="") -> list[tuple[str, tuple | None]]:
    """Every span in a tree, with where it hangs, as plain tuples (text included)."""
    out: list[tuple[str, tuple | None]] = []
    if isinstance(node, tuple):
        for i, item in enumerate(node):
            out += spans(item, f"{path}[{i}]")
    elif dataclasses.is_dataclass(node):
        for field in dataclasses.fields(node):
            value = getattr(node, field.name)
            where = f"{path}.{field.name}"
            if field.name.endswith("span"):
                out.append((where, value and dataclasses.astuple(value) + (value.text,)))
            else:
                out += spans(value, where)
    return out


def outcome(text: str, fast: bool):
    """The tree and its spans, or the error's message, place and hint; a note the fast
    path shares with an earlier line is given spans of its own (``fastpath.own``)."""
    try:
        tree = parse_score(text, "t.drum", fast=fast)
    except SourceError as error:
        span = error.span
        return "error", error.message, span and dataclasses.astuple(span), error.hint
    owned = tuple(fastpath.own(n) if isinstance(n, ast.Note) else n for n in tree.statements)
    tree = dataclasses.replace(tree, statements=owned)
    return "tree", tree, spans(tree.statements)


def assert_same(text: str) -> None:
    assert outcome(text, fast=True) == outcome(text, fast=False)


@pytest.mark.parametrize("path", SCORES, ids=lambda p: p.name)
def test_every_shipped_score_parses_to_the_same_tree_and_spans(path):
    text = path.read_text(encoding="utf-8")
    assert_same(text)


def test_alive_is_mostly_read_by_the_fast_path():
    text = (ROOT / "scores" / "alive.drum").read_text(encoding="utf-8")
    notes = sum(isinstance(s, ast.Note | ast.Rest) for s in parse_score(text).statements)
    assert len(fastpath.split("alive.drum", text).fast) >= notes // 2


def test_a_plain_note_line_is_read_with_lark_spans():
    text = "i +0.02s prep stretch=0.02 range=0.05..0.1 reverse ; c\n"
    split = fastpath.split("t.drum", text)
    assert [line for line, _ in split.fast] == [1]
    assert split.rest_text == "\n"
    note = split.fast[0][1]
    assert note == ast.Note(
        ast.Position("after_end", ast.Quantity(0.02, "s", "0.02s")),
        "prep",
        (
            ast.Arg("stretch", ast.Quantity(0.02, "", "0.02")),
            ast.Arg(
                "range", ast.Range(ast.Quantity(0.05, "", "0.05"), ast.Quantity(0.1, "", "0.1"))
            ),
            ast.Arg("reverse", None),
        ),
    )
    assert (note.span.column, note.span.end_column) == (1, 51)
    assert_same(text)


@pytest.mark.parametrize(
    "text",
    [
        "motif m {\n  i 0s a\n}\ni 0s a\n",  # inside a block: lark's
        "i 0s a \\\n  stretch=2\ni 1s b\n",  # continued on the next line
        "tempo 120 \\\ni 0s a\n",  # a continuation line is no statement of its own
        "/* i 0s a\n i 1s b */ i 2s c\ni 3s d\n",  # inside a block comment
        "i 0s a x=[1, 2]\ni 1s b x=f(1) y=1+2\n",  # values the fast path leaves to lark
        'i 0s a ; { "\ni 1s b\n',  # a brace in a comment opens nothing
        'i 0s a s="{"\ni 1s b\n',
        "repeat 2 {\n i + a\n}\nrest + 1b\ni + .\n",
        "i 0s a\r\ni 1s b\r\n",
        "i 0s a\n\n\n   ; only a comment\ni 1:1 b",  # the last line without a newline
    ],
)
def test_multi_line_constructs_parse_as_lark_parses_them(text):
    assert_same(text)


@pytest.mark.parametrize(
    "text",
    [
        "i 0s a\ni 1/0s b\n",  # division by zero (a conversion error)
        "i 0s a\ni 1s b\ntempo\ni 2s c\n",  # a syntax error among fast lines
        "i 1:1+1/0 a\ni 0s\n",  # the conversion error comes after lark's syntax error
        "i 0s a\nmotif m {\n i 0s a\n",  # an unclosed block
        "i 0s a\ninclude x\n",  # an unknown statement word
        "i 0s a x=1" + "1" * 40 + "\n",  # too many digits
        "i 0s a\n/* never closed\ni 1s b\n",
        "i 0s a\n}\ni 1s b\n",
    ],
)
def test_errors_are_reported_where_lark_reports_them(text):
    kind, *_ = outcome(text, fast=True)
    assert kind == "error"
    assert_same(text)


# ---------------------------------------------------------------- generated lines


def mostly(common: list[str], odd: list[str]) -> st.SearchStrategy[str]:
    """Mostly one of ``common``, sometimes one of ``odd`` (what lark may refuse)."""
    return st.sampled_from(common * 12 + odd)


NUMBERS = mostly(
    ["0", "1", "-2", "0.5", "12.25", "1/3", "1e3", "1.5e-2", "3E+2"],
    ["2/0", "1.", ".5", "00", "1" * 40],
)
UNITS = mostly(
    ["", "s", "ms", "b", "smp", "rad", "deg", "%", "°", "µs", "rad/s", "m/s²", "deg/s^2", "m/s2"],
    ["e", "E5", "x1", "/2", "_", "m/"],
)
QUANTITY = st.builds(lambda n, u: n + u, NUMBERS, UNITS)
NAME = mostly(
    ["a", "prep", "single", "x_1", "_", "A9", "irest", "untilx"], ["i", "rest", "until", "é", "1a"]
)
POSITION = st.one_of(
    QUANTITY,
    st.builds(lambda q: "+" + q, QUANTITY),
    st.builds(lambda q: "^+" + q, QUANTITY),
    st.just("+"),
    st.just("^+"),
    st.builds(
        lambda bar, beat, frac: f"{bar}:{beat}{frac}",
        st.sampled_from(["1", "12", "0"]),
        st.sampled_from(["1", "2.5", "3.", "x"]),
        st.sampled_from(["", "+1/3", "-1/4", "+1/0", ":2", "+1"]),
    ),
)
ATOM = st.one_of(QUANTITY, NAME, st.just("."))
VALUE = st.one_of(
    ATOM,
    st.builds(lambda lo, sep, hi: f"{lo}{sep}..{sep}{hi}", ATOM, st.sampled_from(["", " "]), ATOM),
    st.sampled_from(["[1, 2]", '"s"', "f(1)", "a+b", "1 + 2", "..", "-", "f (x)", "1 until"]),
)
ARG = st.one_of(
    NAME,
    st.builds(
        lambda k, eq, v: f"{k}{eq}{v}", NAME, st.sampled_from(["=", " = ", "=\t", " ="]), VALUE
    ),
)
SEP = mostly([" ", "  ", "\t", "\f"], [""])
TAIL = mostly(
    ["", " ", " ; c", ";c", " // c { ", "//", "\r"], [" \\", " /* c */", " ; \\", " }", " -> 1"]
)


@st.composite
def note_lines(draw) -> str:
    keyword = draw(st.sampled_from(["i", "i", "i", "rest", "ix", "play"]))
    parts = [keyword, draw(POSITION)]
    if keyword == "rest":
        parts.append(draw(QUANTITY))
    else:
        parts.append(draw(st.one_of(NAME, st.just("."))))
    parts += draw(st.lists(ARG, max_size=4))
    line = draw(SEP.filter(bool)).join(parts[:2])
    for part in parts[2:]:
        line += draw(SEP) + part
    return draw(st.sampled_from(["", " ", "\t"])) + line + draw(TAIL)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(note_lines())
def test_a_generated_note_line_is_read_as_lark_reads_it_or_left_to_lark(line):
    try:
        read = fastpath.read_line("t.drum", line + "\n", 0, 1)
    except SourceError:  # a value's own error (a zero denominator): lark's reading fails too
        assert outcome(line + "\n", fast=False)[0] == "error"
        read = None
    if read is not None:  # lark must accept the line and build that very node
        kind, tree, tree_spans = outcome(line + "\n", fast=False)
        assert kind == "tree", tree
        assert tree.statements == (read[0],)
        assert spans((read[0],)) == tree_spans
    assert_same(line + "\n")


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.one_of(
            note_lines(),
            st.sampled_from(
                [
                    "motif m {",
                    "}",
                    "repeat 2 {",
                    "/* c",
                    "c */",
                    "tempo 120",
                    "",
                    "; c",
                    'orchestra "rdp"',
                    "  ",
                    "tempo 1:1 90 \\",
                    "dynamics mf",
                ]
            ),
        ),
        max_size=8,
    ),
    st.sampled_from(["\n", "\r\n"]),
)
def test_a_generated_score_parses_as_lark_parses_it(lines, newline):
    assert_same(newline.join(lines) + newline)


REPEATED = [
    "i 0.5s single stretch=0.2",
    "i +0.02s single stretch=0.25 reverse",
    "  i +0.02s prep stretch=0.02 range=0..0.1 ; comment",
    "i +0.02s single range=-0.2623..0.2 dyn=mf",
    "rest +0.1s 0.5s angle=0.1",
    "i ^+0.1s . stretch=.",
    "i 2:1.5 single dyn=f",
]


def test_a_repeated_line_is_copied_onto_its_own_line_with_lark_spans():
    # The fast path reads each distinct line text once: a later note line holding the
    # same text shares that note's position and arguments (``origin``), with a span of
    # its own; ``own`` gives it every span on its own line, as lark reads it.
    body = []
    for k in range(3):
        body += REPEATED
        body += ["motif m {", REPEATED[1], "}"] if k == 1 else [""]
    text = 'orchestra "rdp"\ntempo 120\n' + "\n".join(body) + "\n" + REPEATED[0]
    assert_same(text)
    tree = parse_score(text, "t.drum")
    notes = [n for n in tree.statements if isinstance(n, ast.Note)]
    lines = [n.span.line for n in notes]
    assert len(set(lines)) == len(lines) == 3 * 6 + 1  # the motif's note is in its body
    first, again = notes[0], notes[6]  # both ``i 0.5s single stretch=0.2``
    assert first.origin is None and again.origin == first.span.line
    assert again.position is first.position and again.args is first.args
    assert fastpath.own(again).args[0].span.line == again.span.line != first.span.line


def test_an_error_on_a_repeated_line_is_reported_on_each_line(tmp_path, capsys):
    from drumc import cli

    bad = "i +0.5s single stretch=-1"
    path = tmp_path / "r.drum"
    path.write_text(f'orchestra "rdp"\n{bad}\n{bad}\ni +0.5s single\n{bad}\n', encoding="utf-8")
    assert cli.main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    col = bad.index("stretch") + 1
    for line in (2, 3, 5):
        assert f"r.drum:{line}:{col}" in err


# ---------------------------------------------------------------- shared notes, at their line


def _errors(text: str) -> list[tuple[int, int]]:
    from drumc.errors import DrumcError
    from drumc.frontend import program_from_text

    try:
        program_from_text(text, "t.drum")
    except DrumcError as error:
        return [(e.span.line, e.span.column) for e in getattr(error, "errors", [error])]
    return []


def test_a_repeated_line_with_an_error_reports_it_at_each_line():
    assert _errors("i 0.5s single stretch=-1\n" * 3) == [(1, 15), (2, 15), (3, 15)]


def test_a_repeated_line_warns_at_each_line(recwarn):
    from drumc.frontend import program_from_text

    program_from_text("tempo 120\n" + "i +1b single dur=0.3\n" * 3, "t.drum")
    where = [str(w.message).split(": ")[0] for w in recwarn.list]
    assert where == ["t.drum:2:18", "t.drum:3:18", "t.drum:4:18"]


def test_a_value_carried_from_a_repeated_line_is_reported_where_it_was_written():
    """Line 3 carries theta0= from line 2, whose text line 1 has too: the value is
    line 2's (a sigmoid stroke has no theta0), as lark's reading has it."""
    text = "i 0.5s single theta0=0.1rad\n" * 2 + "i +0.5s prep theta0=.\n"
    assert _errors(text) == [(2, 15)]
