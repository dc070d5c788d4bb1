"""Text → syntax tree, for orchestra (.orc) and score (.drum) files.

The grammar is ``lang/drumc.lark``.  Lark's exceptions never leave this
module: every syntax error becomes a :class:`~drumc.errors.SourceError` with a
span and the list of what would have been accepted there.
"""

from __future__ import annotations

import hashlib
import re
import sys
from functools import lru_cache

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedInput, UnexpectedToken

from ..errors import SourceError, Span, did_you_mean
from ..limits import MAX_DIGITS, MAX_NESTING
from ..resources import data_dir
from . import ast

# How terminals are named in "expected ..." messages.
_TERMINAL_NAMES = {
    "QUANTITY": "a number",
    "NAME": "a name",
    "STRING": 'a "string"',
    "BARBEAT": "a bar:beat position",
    "AFTER_END": "+offset",
    "AFTER_START": "^+offset",
    "_NL": "end of line",
    "$END": "end of file",
    "PLUS": "'+'",
    "EQUAL": "'='",
    "LPAR": "'('",
    "RPAR": "')'",
    "LSQB": "'['",
    "RSQB": "']'",
    "LBRACE": "'{'",
    "RBRACE": "'}'",
    "COMMA": "','",
    "DOT": "'.'",
}

# A number without a fraction or an exponent, short enough that its digits
# cannot exceed MAX_DIGITS: what most QUANTITY tokens are (see _ToAst._quantity).
_PLAIN_QUANTITY = re.compile(r"(-?\d+(?:\.\d+)?)([^/eE\d.]*)", re.S)
_QUANTITY = re.compile(r"(-?\d+(?:\.\d+)?)(?:/(\d+))?([eE][+-]?\d+)?(.*)", re.S)
_BARBEAT = re.compile(r"(\d+):(\d+(?:\.\d+)?)(?:([+-])(\d+)/(\d+))?")


try:  # lark's own compiled accelerator: the same parser, about 1.5x faster
    import lark_cython

    _ACCELERATOR = {"_plugins": lark_cython.plugins}
except ImportError:
    _ACCELERATOR = {}


# Line ends as written in the grammar, and possessively (Python 3.11+): the same tokens,
# but the regex engine no longer saves its state at every line of a run.  The fast
# path leaves lark a bare newline per note line: in a 4-hour score that state was a
# 25 MB peak.
LINE_ENDS = r"_NL: /(\r?\n[\t ]*)+/"
LINE_ENDS_POSSESSIVE = r"_NL: /(?:\r?\n[\t ]*)++/"


@lru_cache(maxsize=1)
def _lark() -> Lark:
    grammar = (data_dir("lang") / "drumc.lark").read_text(encoding="utf-8")
    if sys.version_info >= (3, 11):
        assert LINE_ENDS in grammar
        grammar = grammar.replace(LINE_ENDS, LINE_ENDS_POSSESSIVE)
    return Lark(
        grammar,
        cache=_tables(grammar),
        start=["orchestra", "score", "lone_value"],
        parser="lalr",
        # Spans are computed from the tokens in _ToAst: lark's propagate_positions
        # would double the parse time.  Keywords are kept so spans start at them.
        keep_all_tokens=True,
        maybe_placeholders=True,
        **_ACCELERATOR,
    )


def _tables(grammar: str) -> str | bool:
    """Where lark keeps its analysis of the grammar (``cache=``: 7 ms to load, against
    0.1 s to build), or False.  Lark stores a pickle there, so only in a folder of the
    user's cache that is the user's own (``drumc.cache.owner_only``); lark checks the
    grammar, its options and its version against what it stored."""
    from ..cache import cache_dir, owner_only

    folder = cache_dir() / "parser"
    path = folder / f"lark-{hashlib.sha256(grammar.encode()).hexdigest()[:16]}.pickle"
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    except OSError:
        return False
    return str(path) if owner_only(path) else False


def parse_orchestra(text: str, file: str = "<orchestra>") -> ast.OrchestraFile:
    """Parse orchestra source text into an :class:`~drumc.lang.ast.OrchestraFile`."""
    statements = _parse(text, file, "orchestra")
    return ast.OrchestraFile(tuple(statements), file, text)


def parse_score(text: str, file: str = "<score>", *, fast: bool = True) -> ast.ScoreFile:
    """Parse score source text into a :class:`~drumc.lang.ast.ScoreFile`.

    The plain note and rest lines are read by :mod:`drumc.lang.fastpath`
    (``fast=False``: lark reads every line); the tree is the same either way,
    once each note that shares an earlier line's position and arguments
    (``ast.Note.origin``) is given spans of its own (``fastpath.own``).
    A score with any error is parsed again by lark alone, so that its first
    error is the one lark reports.
    """
    if fast:
        try:
            statements = _parse_split(text, file)
        except SourceError:
            statements = _parse(text, file, "score")
    else:
        statements = _parse(text, file, "score")
    return ast.ScoreFile(tuple(statements), file, text)


def _parse_split(text: str, file: str) -> list:
    """The fast path's statements and lark's, merged in the order written."""
    from . import fastpath

    _check_nesting(text, file)
    split = fastpath.split(file, text)
    if not split.fast:
        return _parse(text, file, "score")
    try:
        tree = _lark().parse(split.rest_text + "\n", start="score")
    except UnexpectedInput:
        raise SourceError("syntax error", None) from None  # lark alone reports it
    slow = _ToAst(file, text)._convert(tree).children
    return fastpath.merge(split.fast, slow)


def parse_value(text: str, file: str = "<value>") -> ast.Value:
    """Parse one value (``curve(0s 10, 1s 100)``, ``miniball``) as written after ``key=``."""
    try:
        tree = _lark().parse(text, start="lone_value")
    except UnexpectedInput as error:
        raise _syntax_error(error, file, text) from None
    return _ToAst(file, text)._convert(tree)


def _parse(text: str, file: str, start: str) -> list:
    _check_nesting(text, file)
    try:
        tree = _lark().parse(text + "\n", start=start)
    except UnexpectedInput as error:
        raise (
            _unclosed_block(error, file, text)
            or _unknown_statement(error, file, text, start)
            or _syntax_error(error, file, text)
        ) from None
    return _ToAst(file, text)._convert(tree).children


# Braces, and what may hold a brace without opening a block: strings and comments.
_BLOCK_TOKENS = re.compile(r'[{}]|"[^"\n]*"?|;[^\n]*|//[^\n]*|/\*.*?(?:\*/|\Z)', re.S)


def _place(text: str, offset: int) -> tuple[int, int]:
    """1-based (line, column) of a character offset."""
    line = text.count("\n", 0, offset) + 1
    return line, offset - (text.rfind("\n", 0, offset) + 1) + 1


def _check_nesting(text: str, file: str) -> None:
    """Blocks ({ … }) nest at most MAX_NESTING deep: the stages after the parser recurse."""
    if text.count("{") <= MAX_NESTING:
        return
    depth = 0
    for match in _BLOCK_TOKENS.finditer(text):
        token = match.group()
        depth += {"{": 1, "}": -1}.get(token, 0)
        if depth > MAX_NESTING:
            line, column = _place(text, match.start())
            raise SourceError(
                f"blocks nest more than {MAX_NESTING} deep here",
                Span(file, line, column, text=text),
                hint="flatten the nesting: play a motif, or repeat fewer levels",
            )


def _open_braces(text: str, end: int) -> list[int]:
    """Offsets of the ``{`` still open at offset ``end``, outermost first."""
    stack: list[int] = []
    for match in _BLOCK_TOKENS.finditer(text, 0, end):
        if match.group() == "{":
            stack.append(match.start())
        elif match.group() == "}" and stack:
            stack.pop()
    return stack


def _unclosed_block(error: UnexpectedInput, file: str, text: str) -> SourceError | None:
    """The file ends inside a block: the error is at the ``{`` left open, not at the end."""
    if not (isinstance(error, UnexpectedToken) and error.token.type == "$END"):
        return None
    if "RBRACE" not in _expected(error):
        return None
    stack = _open_braces(text, len(text))
    if not stack:
        return None
    line, column = _place(text, stack[-1])
    span = Span(file, line, column, line, column + 1, text=text)
    return SourceError(
        "this '{' is never closed: '}' is missing",
        span,
        hint="end the block with '}' on a line of its own after its last statement",
    )


def _open_block_hint(error: UnexpectedToken, text: str) -> str | None:
    """Inside a block a statement that cannot stand there often means a missing '}'."""
    start = getattr(error.token, "start_pos", None)
    if "RBRACE" not in _expected(error) or start is None:
        return None
    stack = _open_braces(text, start)
    if not stack:
        return None
    line, column = _place(text, stack[-1])
    return f"the block opened by '{{' at {line}:{column} is still open: is its '}}' missing?"


def _terminal_name(name: str) -> str:
    """How a terminal is named in a message: never lark's internal ``__ANON_0``."""
    if name in _TERMINAL_NAMES:
        return _TERMINAL_NAMES[name]
    try:
        pattern = _lark().get_terminal(name).pattern
    except KeyError:
        return name.strip("_").lower().replace("_", " ")
    if pattern.type == "str":
        return repr(pattern.value)
    if name.startswith("__"):  # an anonymous /regex/ written inline in the grammar
        return f"text matching /{pattern.value}/"
    return name.lower().replace("_", " ")


def _syntax_error(error: UnexpectedInput, file: str, text: str) -> SourceError:
    line = max(1, getattr(error, "line", 1) or 1)
    column = max(1, getattr(error, "column", 1) or 1)
    span = Span(file, line, column, line, column + 1, text=text)
    expected = sorted({_terminal_name(t) for t in _expected(error)})
    wanted = f"; expected {_join(expected)}" if expected else ""
    if isinstance(error, UnexpectedCharacters):
        pos = error.pos_in_stream or 0  # typed Optional; always set for UnexpectedCharacters
        if text.startswith("/*", pos):
            span = Span(file, line, column, line, column + 2, text=text)
            return SourceError("this /* comment is never closed: */ is missing", span)
        char = text[pos] if pos < len(text) else "end of file"
        return SourceError(f"unexpected character {char!r}{wanted}", span)
    if isinstance(error, UnexpectedToken):
        token = error.token
        if token.type == "$END":
            return SourceError(f"unexpected end of file{wanted}", span)
        if token.type == "_NL":
            return SourceError(f"unexpected end of line{wanted}", span)
        width = len(token.value) or 1
        span = Span(file, line, column, line, column + width, text=text)
        return SourceError(
            f"unexpected {token.value!r}{wanted}", span, hint=_open_block_hint(error, text)
        )
    return SourceError(f"syntax error{wanted}", span)


@lru_cache(maxsize=2)
def _statement_keywords(start: str) -> frozenset[str]:
    """The words that can begin a statement of a ``start`` file, read from the grammar."""
    lark = _lark()
    try:
        lark.parse("@\n", start=start)
    except UnexpectedInput as error:
        patterns = (lark.get_terminal(name).pattern for name in _expected(error))
        return frozenset(p.value for p in patterns if p.type == "str" and p.value.isalpha())
    return frozenset()


def _unknown_statement(error, file: str, text: str, start: str) -> SourceError | None:
    """A line that does not begin with a statement word: name the word and suggest one.

    Lark alone would report a later token: ``include`` in a score lexes as the
    note keyword ``i`` followed by ``nclude``.
    """
    lines = text.splitlines()
    line = getattr(error, "line", 0) or 0
    if not 1 <= line <= len(lines):
        return None
    if line > 1 and lines[line - 2].rstrip().endswith("\\"):
        return None  # a continuation line starts mid-statement
    match = re.match(r"([ \t]*)([A-Za-z_]\w*)", lines[line - 1])
    keywords = _statement_keywords(start)
    if match is None or match[2] in keywords:
        return None
    word, column = match[2], len(match[1]) + 1
    span = Span(file, line, column, line, column + len(word), text=text)
    hint = did_you_mean(word, sorted(keywords))
    other = "orchestra" if start == "score" else "score"
    if word in _statement_keywords(other):
        where = "an orchestra (.orc)" if other == "orchestra" else "a score (.drum)"
        hint = f"{word!r} belongs in {where} file"
    kind = "a score" if start == "score" else "an orchestra"
    return SourceError(
        f"unknown statement {word!r}; {kind} line starts with {_join(sorted(keywords))}",
        span,
        hint=hint,
    )


def _expected(error: UnexpectedInput) -> set[str]:
    if isinstance(error, UnexpectedToken):
        return set(error.expected or ())
    return set(getattr(error, "allowed", None) or ())


def _join(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " or " + items[-1]


def _check_digits(text: str, span: Span | None, *parts: str | None) -> None:
    """The lexical half of the validation layer: no part of a number longer than MAX_DIGITS."""
    for part in parts:
        # len() first: the digit count only matters for the rare long token.
        if part is not None and len(part) > MAX_DIGITS and sum(map(str.isdigit, part)) > MAX_DIGITS:
            shown = text if len(text) <= 40 else text[:37] + "..."
            raise SourceError(
                f"number {shown!r} has more than {MAX_DIGITS} digits: no drumc value needs that",
                span,
            )


def parse_quantity_text(text: str, span: Span | None = None) -> ast.Quantity:
    """``"1/3b"`` → Quantity(0.333…, "b", "1/3b")."""
    match = _QUANTITY.fullmatch(text)
    if not match:
        raise SourceError(f"malformed number {text!r}", span)
    number, denominator, exponent, unit = match.groups()
    _check_digits(text, span, number, denominator, exponent)
    value = float(number + (exponent or ""))
    if denominator is not None:
        if int(denominator) == 0:
            raise SourceError(f"division by zero in {text!r}", span)
        value /= int(denominator)
    return ast.Quantity(value, unit, text, span)


def barbeat_position(text: str, span: Span) -> ast.Position:
    """A BARBEAT token's position (also read by drumc.lang.fastpath)."""
    match = _BARBEAT.fullmatch(text)
    assert match is not None  # the grammar's BARBEAT terminal has this form
    bar, beat, sign, num, den = match.groups()
    _check_digits(text, span, bar, beat, num, den)
    value = float(beat)
    if num is not None:
        if int(den) == 0:
            raise SourceError(f"division by zero in {text!r}", span)
        value += (1 if sign == "+" else -1) * int(num) / int(den)
    return ast.Position("barbeat", None, int(bar), value, span)


# Tokens that carry a value; all others (keywords, punctuation) only extend spans.
_VALUE_TOKENS = frozenset({"QUANTITY", "BARBEAT", "NAME", "STRING", "AFTER_END", "AFTER_START"})


class _Meta:
    """The extent of a rule's tokens (what lark's ``meta`` would hold)."""

    __slots__ = ("line", "column", "end_line", "end_column", "empty")

    def __init__(self, first, last):
        self.empty = first is None
        if first is not None:
            self.line, self.column = first.line, first.column
            self.end_line, self.end_column = last.end_line, last.end_column


class _ToAst:
    """Tree → dataclasses; every node gets the span of its tokens.

    A plain recursive walk: one converter per rule (or alias), called as
    ``rule(self, meta, *children)`` with the value tokens and converted
    subtrees as children.  The converters are this class's public methods and
    one per declaration kind, collected in ``CONVERTERS``.
    """

    def __init__(self, file: str, text: str):
        self.file = file
        self.text = text

    def _convert(self, tree: Tree):
        return self._walk(tree)[0]

    def _walk(self, tree: Tree):
        """(converted tree, first token, last token) — the tokens bound its span."""
        children: list[object] = []  # converted subtrees, value tokens, None for an absent [x]
        first, last = None, None
        append = children.append
        walk = self._walk
        for child in tree.children:
            if child is None:  # an absent [optional]
                append(None)
                continue
            if isinstance(child, Tree):
                value, head, tail = walk(child)
                append(value)
                if head is None:
                    continue
            else:  # a token (lark's, or lark_cython's)
                kind = child.type
                if kind == "_NL":
                    continue
                head = tail = child
                if kind == "QUANTITY":
                    append(self._quantity(child))
                elif kind in _VALUE_TOKENS:
                    append(child)
            if first is None:
                first = head
            last = tail
        meta = _Meta(first, last)
        converter = CONVERTERS.get(tree.data)
        if converter is None:
            raise SourceError(f"the grammar rule {tree.data!r} has no converter", self._span(meta))
        return converter(self, meta, *children), first, last

    def _span(self, meta) -> Span | None:
        if getattr(meta, "empty", True):
            return None
        return Span(self.file, meta.line, meta.column, meta.end_line, meta.end_column, self.text)

    def _quantity(self, token: Token) -> ast.Quantity:
        """A QUANTITY token's value; the common plain forms (``0.02s``, ``5000smp``) directly."""
        text = token.value
        match = _PLAIN_QUANTITY.fullmatch(text)
        span = self._token_span(token)
        if match is None or len(text) > MAX_DIGITS:
            return parse_quantity_text(text, span)
        return ast.Quantity(float(match[1]), match[2], text, span)

    def _token_span(self, token: Token) -> Span:
        # lark types a token's position Optional; the parser always sets it.
        line, column = token.line or 1, token.column or 1
        return Span(self.file, line, column, token.end_line, token.end_column, self.text)

    # -- files and blocks
    def orchestra(self, meta, *statements):
        return _Children(statements)

    score = orchestra

    def block(self, meta, *statements):
        return tuple(statements)

    def lone_value(self, meta, value):
        return value

    # -- orchestra
    def family(self, meta, name, first, last, *args):
        return ast.Family(name.value, first.value, last.value, tuple(args), self._span(meta))

    def include(self, meta, path):
        return ast.Include(path.value[1:-1], self._span(meta))

    def dynamics_table(self, meta, *args):
        return ast.DynamicsDecl(tuple(args), self._span(meta))

    # -- score
    def use_orchestra(self, meta, name):
        return ast.UseOrchestra(name.value[1:-1], self._span(meta))

    def use_controller(self, meta, name):
        return ast.UseController(name.value, self._span(meta))

    def tempo(self, meta, position, bpm, ramp=None):
        to, until = ramp if ramp else (None, None)
        return ast.Tempo(position, bpm, to, until, self._span(meta))

    def ramp(self, meta, to, until):
        return (to, until)

    def dynamics(self, meta, position, level, hairpin=None):
        to, until = hairpin if hairpin else (None, None)
        return ast.Dynamics(position, self.name(meta, level), to, until, self._span(meta))

    def hairpin(self, meta, to, until):
        return (self.name(meta, to), until)

    def meter(self, meta, position, signature):
        return ast.Meter(position, signature, self._span(meta))

    def origin(self, meta, time):
        return ast.Origin(time, self._span(meta))

    def home(self, meta, angle):
        return ast.Home(angle, self._span(meta))

    def anchor(self, meta, mode):
        return ast.Anchor(mode.value, self._span(meta), self._token_span(mode))

    def sticking(self, meta, mode):
        return ast.StickingMode(mode.value, self._span(meta))

    def tails(self, meta, mode):
        return ast.Tails(mode.value, self._span(meta), self._token_span(mode))

    def motif(self, meta, name, body):
        return ast.Motif(name.value, body, self._span(meta))

    def note(self, meta, position, stroke, *args):
        name, span = stroke
        return ast.Note(position, name, tuple(args), self._span(meta), span)

    def stroke_name(self, meta, name):
        return name.value, self._token_span(name)

    def stroke_carry(self, meta):
        return None, self._span(meta)

    def rest(self, meta, position, duration, *args):
        return ast.Rest(position, duration, tuple(args), self._span(meta))

    def play(self, meta, name, position, *args):
        return ast.Play(name.value, position, tuple(args), self._span(meta))

    def repeat(self, meta, count, position, *rest):
        *args, body = rest
        return ast.Repeat(count, position, tuple(args), body, self._span(meta))

    # -- positions
    def pos_barbeat(self, meta, token):
        return barbeat_position(token.value, self._token_span(token))

    def pos_abs(self, meta, quantity):
        return ast.Position("abs", quantity, span=self._span(meta))

    def pos_after_end(self, meta, token=None):
        if token is None or token.value == "+":
            return ast.Position("after_end", None, span=self._span(meta))
        span = self._token_span(token)
        offset = parse_quantity_text(token.value[1:], span)
        return ast.Position("after_end", offset, span=span)

    def pos_after_start(self, meta, token):
        offset = parse_quantity_text(token.value[2:], self._token_span(token))
        return ast.Position("after_start", offset, span=self._token_span(token))

    # -- values
    def kwarg(self, meta, key, value):
        return ast.Arg(key.value, value, self._span(meta))

    def flag(self, meta, key):
        return ast.Arg(key.value, None, self._span(meta))

    def callarg(self, meta, seq):
        return ast.Arg(None, seq, self._span(meta))

    def sum(self, meta, *terms):
        return ast.Sum(tuple(terms), self._span(meta))

    def range(self, meta, lo, hi):
        return ast.Range(lo, hi, self._span(meta))

    def call(self, meta, name, *args):
        return ast.Call(name.value, tuple(a for a in args if a is not None), self._span(meta))

    def list(self, meta, *items):
        return ast.ListValue(tuple(i for i in items if i is not None), self._span(meta))

    def seq(self, meta, *items):
        return ast.Seq(tuple(items), self._span(meta))

    def name(self, meta, token):
        return ast.Name(token.value, self._token_span(token))

    def string(self, meta, token):
        return ast.String(token.value[1:-1], self._token_span(token))

    def carry(self, meta):
        return ast.Carry(self._span(meta))


def _declaration(kind: str):
    """The converter of ``KIND NAME key=value …`` (stick, drum, controller, stroke)."""

    def convert(self, meta, name, *args):
        return ast.Decl(kind, name.value, tuple(args), self._span(meta))

    return convert


# Grammar rule or alias → converter; tests/test_statements.py checks that every rule has one.
CONVERTERS = {
    **{name: fn for name, fn in vars(_ToAst).items() if not name.startswith("_")},
    **{kind: _declaration(kind) for kind in ast.DECLARATIONS},
}


class _Children:
    """The statements of a whole file (a plain holder, so ``transform`` returns it)."""

    def __init__(self, children):
        self.children = list(children)
