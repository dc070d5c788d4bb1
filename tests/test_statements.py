"""Every grammar rule has its converter and every statement its handler.

A new statement is one grammar rule, one converter, one AST node and one
handler per stage (jinja2's ``Parser.parse_statement`` table); these tests
fail when one of them is missing, and a statement without a handler is a
DrumcError at its line, never an AttributeError.
"""

import typing
from dataclasses import dataclass

import pytest
from lark import Tree

from drumc import place
from drumc.errors import DrumcError, SourceError
from drumc.lang import ast, parser, resolve, score


def _tree_names() -> set[str]:
    """What the nodes of a parse tree can be called: each rule's alias, else its
    name; lark's helper rules and ``?rules`` that always inline their one child
    never make a node."""
    names = set()
    for rule in parser._lark().rules:
        if rule.origin.name.startswith("_"):
            continue
        if rule.alias is None and rule.options.expand1 and len(rule.expansion) == 1:
            continue
        names.add(rule.alias or rule.origin.name)
    return names


def test_every_grammar_rule_has_a_converter_and_every_converter_a_rule():
    names = _tree_names()
    assert names - set(parser.CONVERTERS) == set(), "rules without a converter"
    assert set(parser.CONVERTERS) - names == set(), "converters without a rule"


def test_every_orchestra_statement_has_a_handler():
    assert set(typing.get_args(ast.OrcStatement)) == set(resolve.HANDLERS)
    assert set(ast.DECLARATIONS) == set(resolve.DECLARATIONS)


def test_every_score_statement_has_a_handler_and_every_event_a_layout():
    statements = set(typing.get_args(ast.ScoreStatement))
    assert statements == set(score.SETTINGS) | set(score.EVENTS)
    assert set(score.SETTINGS) & set(score.EVENTS) == set()
    assert set(typing.get_args(ast.BodyStatement)) == set(score.EVENTS)
    assert set(typing.get_args(score.Event)) == set(place.LAYOUTS)


@dataclass(frozen=True)
class Chord:
    """A statement the language might grow, with no handler yet."""

    span: object = None


NOTE = ast.Note(ast.Position("abs", ast.Quantity(1.0, "s", "1s")), "single")


def _message(build) -> str:
    with pytest.raises(DrumcError) as info:
        build()
    return info.value.format()


def test_a_score_statement_without_a_handler_is_an_error_not_a_crash():
    top = ast.ScoreFile((NOTE, Chord()), "x.drum")
    assert "a score cannot hold a Chord" in _message(lambda: score.resolve_score(top))
    body = ast.ScoreFile((ast.Motif("m", (NOTE, Chord())),), "x.drum")
    assert "a motif or repeat cannot hold a Chord" in _message(lambda: score.resolve_score(body))


def test_an_orchestra_statement_without_a_handler_is_an_error_not_a_crash():
    foreign = ast.OrchestraFile((Chord(),), "x.orc")
    message = _message(lambda: resolve.resolve_orchestra(foreign))
    assert "an orchestra cannot hold a Chord" in message
    cymbal = ast.OrchestraFile((ast.Decl("cymbal", "ride"),), "x.orc")
    assert "cannot declare a 'cymbal'" in _message(lambda: resolve.resolve_orchestra(cymbal))


def test_a_rule_without_a_converter_is_an_error_not_a_crash():
    with pytest.raises(SourceError, match="the grammar rule 'chord' has no converter"):
        parser._ToAst("x.drum", "")._convert(Tree("chord", []))
