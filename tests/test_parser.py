"""Parser: text → AST, compared with trees built by hand; syntax errors as SourceError."""

import os
from pathlib import Path

import pytest

from drumc.errors import SourceError
from drumc.lang import ast
from drumc.lang.parser import parse_orchestra, parse_score


def q(value, unit="", text=None):
    return ast.Quantity(value, unit, text if text is not None else f"{value:g}{unit}")


def test_orchestra_round_trip_against_hand_built_tree():
    text = """
; a comment
stick s length=0.39m pivot=27cm   // another comment
/* a block
   comment */ stroke a from=b grip=curve(0s 10, exp 1s 100) restore=none
family g pp..f theta0=0.1rad..0.5rad x=[1, 2 3]
include "other.orc"
"""
    tree = parse_orchestra(text, "t.orc")
    expected = (
        ast.Decl("stick", "s", (ast.Arg("length", q(0.39, "m")), ast.Arg("pivot", q(27, "cm")))),
        ast.Decl(
            "stroke",
            "a",
            (
                ast.Arg("from", ast.Name("b")),
                ast.Arg(
                    "grip",
                    ast.Call(
                        "curve",
                        (
                            ast.Arg(None, ast.Seq((q(0, "s"), q(10)))),
                            ast.Arg(None, ast.Seq((ast.Name("exp"), q(1, "s"), q(100)))),
                        ),
                    ),
                ),
                ast.Arg("restore", ast.Name("none")),
            ),
        ),
        ast.Family(
            "g",
            "pp",
            "f",
            (
                ast.Arg("theta0", ast.Range(q(0.1, "rad"), q(0.5, "rad"))),
                ast.Arg("x", ast.ListValue((ast.Seq((q(1),)), ast.Seq((q(2), q(3)))))),
            ),
        ),
        ast.Include("other.orc"),
    )
    assert tree.statements == expected


def test_score_round_trip_against_hand_built_tree():
    text = """orchestra "rdp"
tempo 5:1 72 -> 96 until 9:1
meter 9:1 3/4
i 1:2+1/3 gravity_f range=-0.2623..0.35 reverse
i + . stretch=0.5
i +1b single theta0=.
i ^+250ms single grip=9.8 + pulse(period=0.4s duty=5% amp=189)
rest + 2b angle=0.3rad
motif m {
  i 0 single
}
repeat 3 every=1b {
  play m + stretch=2 reverse
}"""
    tree = parse_score(text, "t.drum")
    bb = ast.Position("barbeat", None, 1, 2 + 1 / 3)
    expected = (
        ast.UseOrchestra("rdp"),
        ast.Tempo(
            ast.Position("barbeat", None, 5, 1.0),
            q(72),
            q(96),
            ast.Position("barbeat", None, 9, 1.0),
        ),
        ast.Meter(ast.Position("barbeat", None, 9, 1.0), ast.Quantity(0.75, "", "3/4")),
        ast.Note(
            bb,
            "gravity_f",
            (
                ast.Arg("range", ast.Range(ast.Quantity(-0.2623, "", "-0.2623"), q(0.35))),
                ast.Arg("reverse", None),
            ),
        ),
        ast.Note(ast.Position("after_end"), None, (ast.Arg("stretch", q(0.5)),)),
        ast.Note(ast.Position("after_end", q(1, "b")), "single", (ast.Arg("theta0", ast.Carry()),)),
        ast.Note(
            ast.Position("after_start", q(250, "ms")),
            "single",
            (
                ast.Arg(
                    "grip",
                    ast.Sum(
                        (
                            q(9.8),
                            ast.Call(
                                "pulse",
                                (
                                    ast.Arg("period", q(0.4, "s")),
                                    ast.Arg("duty", q(5, "%")),
                                    ast.Arg("amp", q(189)),
                                ),
                            ),
                        )
                    ),
                ),
            ),
        ),
        ast.Rest(ast.Position("after_end"), q(2, "b"), (ast.Arg("angle", q(0.3, "rad")),)),
        ast.Motif("m", (ast.Note(ast.Position("abs", q(0)), "single"),)),
        ast.Repeat(
            q(3),
            None,
            (ast.Arg("every", q(1, "b")),),
            (
                ast.Play(
                    "m",
                    ast.Position("after_end"),
                    (ast.Arg("stretch", q(2)), ast.Arg("reverse", None)),
                ),
            ),
        ),
    )
    assert tree.statements == expected


def test_spans_point_at_the_source():
    tree = parse_score("\n\n  i 3s single stretch=2\n", "x.drum")
    note = tree.statements[0]
    assert (note.span.file, note.span.line, note.span.column) == ("x.drum", 3, 3)
    assert note.args[0].span.column == 15
    assert note.span.source_line() == "  i 3s single stretch=2"


def test_line_continuation_joins_lines():
    tree = parse_orchestra("stroke a theta0=1 \\\n   omega0=2\n")
    assert [a.key for a in tree.statements[0].args] == ["theta0", "omega0"]


def test_span_equality_is_ignored():
    a = parse_score("i 1s single").statements[0]
    b = parse_score("\n\n\n   i   1s   single").statements[0]
    assert a == b and a.span != b.span


@pytest.mark.parametrize(
    "text, line, column, fragment",
    [
        ("i 1:1\n", 1, 6, "expected"),
        ("i 1:1 single stretch=(", 1, 22, "unexpected '('"),
        ("i 1s sin#gle", 1, 9, "unexpected character '#'"),
        ("motif a {\n i 0 x\n", 1, 9, "this '{' is never closed"),
        ("tempo 5:1 72 -> 96\n", 1, 19, "'until'"),
        ("orchestra rdp\n", 1, 11, 'a "string"'),
        ("i 1:1 single\n\nbogus 3\n", 3, 1, "unknown statement 'bogus'"),
        ("i 1s single\ni 2s single /* never\nclosed\n", 2, 13, "comment is never closed"),
    ],
)
def test_syntax_errors_are_source_errors_with_position(text, line, column, fragment):
    with pytest.raises(SourceError) as info:
        parse_score(text, "bad.drum")
    error = info.value
    assert (error.span.line, error.span.column) == (line, column)
    assert fragment in error.message
    assert error.format().startswith(f"bad.drum:{line}:{column}: error:")


@pytest.mark.parametrize(
    "text, line, column",
    [
        ("motif a {\n  i 0 x\n\ni 1s x\n", 1, 9),
        # The inner block is closed; the outer one, opened at 3:10, is not.
        ("motif a {\n}\nrepeat 2 {\n  repeat 2 {\n    i 0 x\n  }\n", 3, 10),
        ("motif a { i 0 x\n", 1, 9),
        # Braces in comments and strings open nothing.
        ('/* { */ ; {\norchestra "{"\nmotif a { // {\n i 0 x\n', 3, 9),
    ],
)
def test_an_unclosed_brace_is_reported_at_the_brace_not_at_the_end(text, line, column):
    with pytest.raises(SourceError) as info:
        parse_score(text, "open.drum")
    error = info.value
    assert (error.span.line, error.span.column) == (line, column)
    assert "'{' is never closed" in error.message
    assert error.format().splitlines()[2].index("^") == column + 3  # 4-space excerpt indent


def test_a_statement_that_cannot_stand_in_a_block_points_at_the_open_brace():
    with pytest.raises(SourceError) as info:
        parse_score("motif a {\n  i 0 x\nmotif b {\n  i 0 x\n}\n", "open.drum")
    assert (info.value.span.line, info.value.span.column) == (3, 1)
    assert "'{' at 1:9 is still open" in info.value.hint


@pytest.mark.parametrize(
    "text",
    ["tempo 60 -\n", "tempo 1:1 60 ->\n", "i 0 x range=0..\n", "family a pp.. \n", "i 0 x a=[1,\n"],
)
def test_no_message_names_a_terminal_by_larks_internal_name(text):
    with pytest.raises(SourceError) as info:
        parse_score(text, "t.drum")
    message = info.value.format()
    assert "anon" not in message.lower() and "__" not in message


def test_anonymous_terminals_are_named_by_their_text():
    with pytest.raises(SourceError) as info:
        parse_score("tempo 60 -\n", "t.drum")
    assert "'->'" in info.value.message and "'..'" in info.value.message


def test_syntax_error_lists_what_was_expected():
    with pytest.raises(SourceError) as info:
        parse_score("i + single stretch=\n")
    assert "expected" in info.value.message and "a number" in info.value.message


def test_relative_start_needs_no_space_but_plus_alone_is_after_end():
    # `rest + 2b`: "+" is the position, 2b the duration; `rest +2b 1s`: start 2 beats after.
    a = parse_score("rest + 2b").statements[0]
    b = parse_score("rest +2b 1s").statements[0]
    assert a.position == ast.Position("after_end") and a.duration == q(2, "b")
    assert b.position == ast.Position("after_end", q(2, "b")) and b.duration == q(1, "s")


def test_quantity_forms():
    note = parse_score("i 1s x a=1/3b b=1.5e-3s c=9.8m/s^2 d=-15deg e=5%").statements[0]
    values = {a.key: a.value for a in note.args}
    assert values["a"].value == pytest.approx(1 / 3) and values["a"].unit == "b"
    assert values["b"].value == pytest.approx(1.5e-3) and values["b"].unit == "s"
    assert values["c"].unit == "m/s^2"
    assert values["d"].value == -15 and values["d"].unit == "deg"
    assert values["e"] == q(5, "%")


def _fenced_blocks(markdown: str):
    """(language, text) of every fenced code block."""
    blocks, lang, lines = [], None, []
    for line in markdown.splitlines():
        if line.startswith("```"):
            if lang is None:
                lang, lines = line[3:].strip(), []
            else:
                blocks.append((lang, "\n".join(lines)))
                lang = None
        elif lang is not None:
            lines.append(line)
    return blocks


def test_every_example_in_the_reference_parses():
    from drumc.resources import data_dir

    text = (data_dir("lang") / "REFERENCE.md").read_text(encoding="utf-8")
    blocks = [body for lang, body in _fenced_blocks(text) if lang == ""]
    assert len(blocks) > 20
    for block in blocks:
        try:
            parse_score(block, "reference")
        except SourceError:
            parse_orchestra(block, "reference")


def test_pure_python_lark_and_the_accelerator_build_the_same_tree(monkeypatch):
    from drumc.lang import parser as parser_module

    text = (Path(__file__).parent.parent / "scores" / "alive.drum").read_text(encoding="utf-8")
    first = parser_module.parse_score(text, "alive.drum")
    monkeypatch.setattr(parser_module, "_ACCELERATOR", {})
    parser_module._lark.cache_clear()
    try:
        pure = parser_module.parse_score(text, "alive.drum")
    finally:
        parser_module._lark.cache_clear()
    assert pure == first
    assert [s.span for s in pure.statements] == [s.span for s in first.statements]


@pytest.mark.parametrize(
    "text, parse, word, hint",
    [
        ("tmpo 120\n", parse_score, "tmpo", "did you mean 'tempo'?"),
        ("i 1s single\n  motiff a {\n}\n", parse_score, "motiff", "did you mean 'motif'?"),
        ("stick thin length=0.3m\n", parse_score, "stick", "belongs in an orchestra (.orc) file"),
        ("strke a\n", parse_orchestra, "strke", "did you mean 'stroke' or 'stick'?"),
        ("tempo 60\n", parse_orchestra, "tempo", "belongs in a score (.drum) file"),
    ],
)
def test_a_line_with_an_unknown_statement_word_names_it(text, parse, word, hint):
    with pytest.raises(SourceError) as info:
        parse(text, "bad")
    error = info.value
    assert error.message.startswith(f"unknown statement {word!r}")
    assert text.splitlines()[error.span.line - 1][error.span.column - 1 :].startswith(word)
    assert error.span.end_column - error.span.column == len(word)
    assert hint in error.hint


def test_a_continuation_line_is_not_taken_for_a_statement():
    with pytest.raises(SourceError) as info:
        parse_orchestra("stroke a theta0=0 \\\n   length=(\n", "bad.orc")
    assert "unknown statement" not in info.value.message


# ---------------------------------------------------------------- lark's stored tables

ALIVE = Path(__file__).resolve().parent.parent / "scores" / "alive.drum"


def _fresh_lark(monkeypatch, folder: Path):
    from drumc.lang import parser

    monkeypatch.setenv("DRUMC_CACHE_DIR", str(folder))
    parser._lark.cache_clear()
    return parser


def test_stored_tables_parse_as_built_ones(tmp_path, monkeypatch):
    parser = _fresh_lark(monkeypatch, tmp_path / "cache")
    text = ALIVE.read_text(encoding="utf-8")
    built = parse_score(text, "alive.drum")  # builds the tables and stores them
    (stored,) = (tmp_path / "cache" / "parser").glob("lark-*.pickle")
    os.utime(stored, (1e6, 1e6))
    parser._lark.cache_clear()
    again = parse_score(text, "alive.drum")  # loads them
    assert again == built
    assert stored.stat().st_mtime == 1e6  # read, not built and written again
    parser._lark.cache_clear()


def test_damaged_tables_are_built_again(tmp_path, monkeypatch):
    parser = _fresh_lark(monkeypatch, tmp_path / "cache")
    built = parse_score("i 0 single\n", "s.drum")
    (stored,) = (tmp_path / "cache" / "parser").glob("lark-*.pickle")
    stored.write_bytes(b"not lark's tables")
    parser._lark.cache_clear()
    assert parse_score("i 0 single\n", "s.drum") == built
    assert stored.read_bytes() != b"not lark's tables"  # built and stored again
    parser._lark.cache_clear()


def test_tables_are_never_kept_in_a_shared_folder(tmp_path, monkeypatch):
    """Lark's tables are a pickle: a folder others can write to is not used at all."""
    parser = _fresh_lark(monkeypatch, tmp_path / "cache")
    folder = tmp_path / "cache" / "parser"
    folder.mkdir(parents=True)
    folder.chmod(0o777)
    planted = folder / "lark-planted.pickle"
    planted.write_bytes(b"")
    assert parser._tables("grammar") is False
    parse_score("i 0 single\n", "s.drum")
    assert [p.name for p in folder.iterdir()] == [planted.name]  # nothing stored either
    parser._lark.cache_clear()
