"""The score's common lines read without lark: ``i POS STROKE args`` and ``rest POS DUR args``.

A generated score is mostly note lines, and lark's lexer and LALR parser
cost about 50 µs per note line whatever its shape.  This module recognises
the plain note and rest line with one compiled expression per token class
and builds the same :mod:`drumc.lang.ast` nodes, with the same spans, that
:class:`drumc.lang.parser._ToAst` builds from lark's tree.  Every other line
— and any note line that uses more than the subset below — is left to lark:
:func:`split` blanks out the lines it read, lark parses the rest of the file
(line numbers unchanged), and :func:`merge` puts both in the order written.

The grammar (``lang/drumc.lark``) stays the definition.  The subset read here:
positions of every kind, a stroke name or ``.``, flags, and ``key=value``
with a number, a name, ``.`` or a ``lo..hi`` range; a ``;`` or ``//``
comment.  Each token is matched by lark's own terminal expression, taken
whole as lark's lexer takes it (the ``(?=(?P<t>…))(?P=t)`` idiom is an
atomic group: no backtracking into a token), and tried in the order lark's
contextual lexer tries them.  A line is read here only where lark would
start a statement: outside every ``{ }`` block and ``/* */`` comment, and
not after a line ending in ``\\``.  tests/test_fastpath.py checks that
both readings build equal trees and spans.

A note line whose text an earlier line had is not read again: it shares that
note's position and arguments (``ast.Note.origin``, see :func:`own`), a
generated score's dozens of objects a line saved.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, fields

from ..errors import Span
from ..limits import MAX_DIGITS
from ..records import maker
from ..resources import data_dir
from . import ast
from .parser import barbeat_position, parse_quantity_text

# Lark's terminals (lang/drumc.lark), as plain expressions to compose.
_QTY = (
    r"-?\d+(?:\.\d+)?(?:/\d+)?(?:[eE][+-]?\d+)?"
    r"(?:(?:m|rad|deg)/s(?:²|\^2|2)?|[A-Za-z%°µ]+)?"
)
_WORD = r"[A-Za-z_][A-Za-z0-9_]*"


def _keywords() -> list[str]:
    """The grammar's words (``until``, ``rest``, ``i``, …), longest first.

    Where lark's parser state accepts a keyword beside NAME, its lexer reads
    that word as the keyword (``i 0 until`` is an error, not the stroke
    ``until``), so this module reads no NAME that is one.
    """
    grammar = (data_dir("lang") / "drumc.lark").read_text(encoding="utf-8")
    words = set(re.findall(rf'"({_WORD})"', grammar))
    return sorted(words, key=lambda w: (-len(w), w))


_NAME = rf"(?!(?:{'|'.join(_keywords())})(?![A-Za-z0-9_])){_WORD}"
_BARBEAT = r"\d+:\d+(?:\.\d+)?(?:[+-]\d+/\d+)?"
_WS = r"[\t \f]"


def _atomic(name: str, pattern: str) -> str:
    """``pattern`` taken whole, as lark's lexer takes a token (Python 3.10 has no ``(?>``)."""
    return f"(?=(?P<{name}>{pattern}))(?P={name})"


# The position: lark's lexer tries AFTER_END and AFTER_START (priority 3),
# then BARBEAT (2), then QUANTITY and '+'; the first that matches wins.
_POSITION = _atomic(
    "pos",
    rf"(?P<after_end>\+{_QTY})|(?P<after_start>\^\+{_QTY})|(?P<barbeat>{_BARBEAT})"
    rf"|(?P<abs>{_QTY})|(?P<plus>\+)",
)
_HEAD = re.compile(
    rf"{_WS}*(?P<kw>i|rest){_WS}+{_POSITION}{_WS}+"
    rf"(?:{_atomic('dur', _QTY)}|{_atomic('stroke', _NAME)}|(?P<carry>\.))"
)
_ARG = re.compile(
    rf"{_WS}+{_atomic('key', _NAME)}(?:{_WS}*={_WS}*(?:"
    rf"(?:(?:{_atomic('lo_q', _QTY)}|{_atomic('lo_n', _NAME)}){_WS}*\.\.{_WS}*"
    rf"(?:{_atomic('hi_q', _QTY)}|{_atomic('hi_n', _NAME)}))"
    rf"|{_atomic('q', _QTY)}|{_atomic('n', _NAME)}|(?P<dot>\.)))?"
)
# The end of a statement: an optional comment (lark's COMMENT), then the line's end.
_TAIL = re.compile(rf"{_WS}*(?:(?:;|//)[^\n]*)?\r?(?:\n|\Z)")
_BLANK = re.compile(rf"{_WS}*(?:(?:;|//)[^\n]*)?\r?\n")  # a line with no statement
# What changes lark's state across a line: braces, block comments, and what may
# hold a brace or '/*' without opening one (strings, line comments); newlines.
_SCAN = re.compile(r'[{}\n]|"[^"\n]*"?|;[^\n]*|//[^\n]*|/\*.*?(?:\*/|\Z)', re.S)

_PLAIN = re.compile(r"-?\d+(?:\.\d+)?")  # a number whose float() is the value


def _setters(cls, names: str) -> list:
    """The slot setters of a frozen dataclass's fields, checked against ``names``."""
    assert [f.name for f in fields(cls)] == names.split()
    return [cls.__dict__[name].__set__ for name in names.split()]


# A frozen dataclass's __init__ sets each field with object.__setattr__ looked up
# through its globals.  A note line makes about ten spans and three quantities;
# these build each in about half the time, through the slots' own setters.  The
# results are ordinary, equal instances.
def _span_maker():
    new = object.__new__
    set_file, set_line, set_column, set_end_line, set_end_column, set_text = _setters(
        Span, "file line column end_line end_column text"
    )

    def make(file, line, column, end_line, end_column, text) -> Span:
        span = new(Span)
        set_file(span, file)
        set_line(span, line)
        set_column(span, column)
        set_end_line(span, end_line)
        set_end_column(span, end_column)
        set_text(span, text)
        return span

    def moved(s: Span | None, line: int) -> Span:
        """``s`` on another line: the same columns and text (``_moved``)."""
        assert s is not None  # every node read here has its span
        span = new(Span)
        set_file(span, s.file)
        set_line(span, line)
        set_column(span, s.column)
        set_end_line(span, line)
        set_end_column(span, s.end_column)
        set_text(span, s.text)
        return span

    return make, moved


def _quantity_maker():
    new, cls = object.__new__, ast.Quantity
    set_value, set_unit, set_text, set_span = _setters(cls, "value unit text span")

    def make(value, unit, text, span) -> ast.Quantity:
        quantity = new(cls)
        set_value(quantity, value)
        set_unit(quantity, unit)
        set_text(quantity, text)
        set_span(quantity, span)
        return quantity

    return make


(_new_span, _moved_span), _new_quantity = _span_maker(), _quantity_maker()
_new_arg, _new_note, _new_position = maker(ast.Arg), maker(ast.Note), maker(ast.Position)


@dataclass(frozen=True, slots=True)
class Split:
    """A score cut in two: the statements read here, and the text left for lark."""

    fast: list[tuple[int, ast.Note | ast.Rest]]  # (line, node), in line order
    rest_text: str  # the source with every fast line emptied (its newline kept)


class _Line:
    """One source line being read: turns a match's offsets into spans and nodes."""

    __slots__ = ("file", "text", "line", "base", "numbers")

    def __init__(self, file: str, text: str, line: int, start: int, numbers: dict):
        self.file, self.text, self.line, self.base = file, text, line, start - 1
        self.numbers = numbers  # QUANTITY text → (value, unit), for the plain forms

    def span(self, begin: int, end: int) -> Span:
        line, base = self.line, self.base
        return _new_span(self.file, line, begin - base, line, end - base, self.text)

    def quantity(self, begin: int, end: int, skip: int = 0) -> ast.Quantity:
        """A QUANTITY token's value (``skip``: the '+' or '^+' a relative start carries)."""
        text = self.text[begin + skip : end]
        span = self.span(begin, end)
        plain = self.numbers.get(text)
        if plain is None:
            number = _PLAIN.match(text)
            assert number is not None  # a QUANTITY starts with a plain number
            unit = text[number.end() :]
            if len(text) > MAX_DIGITS or unit[:1] in ("/", "e", "E"):
                return parse_quantity_text(text, span)
            plain = self.numbers[text] = (float(number[0]), unit)
        return _new_quantity(plain[0], plain[1], text, span)

    def position(self, m: re.Match) -> ast.Position:
        begin, end = m.span("pos")
        if m["abs"] is not None:
            offset = self.quantity(begin, end)  # the position's span is its number's
            return _new_position("abs", offset, 0, 0.0, offset.span)
        if m["after_end"] is not None:
            offset = self.quantity(begin, end, 1)
            return _new_position("after_end", offset, 0, 0.0, offset.span)
        if m["plus"] is not None:
            return _new_position("after_end", None, 0, 0.0, self.span(begin, end))
        if m["after_start"] is not None:
            offset = self.quantity(begin, end, 2)
            return _new_position("after_start", offset, 0, 0.0, offset.span)
        return barbeat_position(self.text[begin:end], self.span(begin, end))

    def bound(self, m: re.Match, side: str) -> tuple[ast.Quantity | ast.Name, int]:
        """One end of a range, and the offset where it begins."""
        begin, end = m.span(side + "_q")
        if begin >= 0:
            return self.quantity(begin, end), begin
        begin, end = m.span(side + "_n")
        return ast.Name(m[side + "_n"], self.span(begin, end)), begin

    def arg(self, m: re.Match) -> ast.Arg:
        end = m.end()
        key = m["key"]
        value: ast.Value | None
        if m["q"] is not None:
            value = self.quantity(*m.span("q"))
        elif m["n"] is not None:
            value = ast.Name(m["n"], self.span(*m.span("n")))
        elif m["dot"] is not None:
            value = ast.Carry(self.span(*m.span("dot")))
        elif m["lo_q"] is not None or m["lo_n"] is not None:
            (lo, begin), (hi, _) = self.bound(m, "lo"), self.bound(m, "hi")
            value = ast.Range(lo, hi, self.span(begin, end))
        else:  # a flag
            value = None
        return _new_arg(key, value, self.span(m.start("key"), end))


def read_line(
    file: str, text: str, pos: int, line: int, numbers: dict | None = None
) -> tuple[ast.Note | ast.Rest, int] | None:
    """The note or rest on the line starting at ``pos``, and where the next line starts;
    None when the line is not one this module reads.  ``numbers``: the values of the
    plain numbers read so far in this file (a score repeats a few numbers many times)."""
    head = _HEAD.match(text, pos)
    if head is None or (head["kw"] == "i") == (head["dur"] is not None):
        return None
    reader = _Line(file, text, line, pos, {} if numbers is None else numbers)
    end = head.end()
    args = []
    match_arg = _ARG.match
    while (m := match_arg(text, end)) is not None:
        args.append(reader.arg(m))
        end = m.end()
    tail = _TAIL.match(text, end)
    if tail is None:
        return None
    position = reader.position(head)
    span = reader.span(head.start("kw"), end)
    if head["kw"] == "rest":
        duration = reader.quantity(*head.span("dur"))
        return ast.Rest(position, duration, tuple(args), span), tail.end()
    key = None
    if head["carry"] is not None:
        stroke, stroke_span = None, reader.span(*head.span("carry"))
    else:
        stroke, stroke_span = head["stroke"], reader.span(*head.span("stroke"))
        if not any(type(a.value) is ast.Carry for a in args):
            key = text[head.start("kw") : end]
    return _new_note(position, stroke, tuple(args), span, stroke_span, key, None), tail.end()


def _moved_value(v, line: int):
    kind = type(v)
    if kind is ast.Quantity:
        return _new_quantity(v.value, v.unit, v.text, _moved_span(v.span, line))
    if v is None:  # a flag
        return None
    if kind is ast.Name:
        return ast.Name(v.name, _moved_span(v.span, line))
    if kind is ast.Range:
        return ast.Range(
            _moved_value(v.lo, line), _moved_value(v.hi, line), _moved_span(v.span, line)
        )
    assert kind is ast.Carry, kind  # nothing else is read here
    return ast.Carry(_moved_span(v.span, line))


def _moved(n: ast.Note | ast.Rest, line: int) -> ast.Note | ast.Rest:
    """``n``, read on another line, copied onto ``line``: the same text gives the same
    node, its spans at the same columns of the new line."""
    span = _moved_span
    args = tuple([_new_arg(a.key, _moved_value(a.value, line), span(a.span, line)) for a in n.args])
    p = n.position
    if p.offset is None:
        position = _new_position(p.kind, None, p.bar, p.beat, span(p.span, line))
    else:
        offset = _moved_value(p.offset, line)
        where = offset.span if p.span is p.offset.span else span(p.span, line)
        position = _new_position(p.kind, offset, p.bar, p.beat, where)
    if isinstance(n, ast.Rest):
        return ast.Rest(position, _moved_value(n.duration, line), args, span(n.span, line))
    stroke_span = span(n.stroke_span, line)
    return _new_note(position, n.stroke, args, span(n.span, line), stroke_span, n.key, None)


def _shared(n: ast.Note, line: int) -> ast.Note:
    """``n``'s text read again on ``line``: a note of its own span that shares ``n``'s
    position and arguments (``origin``), three objects where a copy takes about twenty.
    What needs their spans on this line asks :func:`own` for them."""
    assert n.span is not None  # every note read here has its span
    span = _moved_span
    return _new_note(
        n.position, n.stroke, n.args, span(n.span, line), span(n.stroke_span, line), n.key,
        n.span.line,
    )  # fmt: skip


def own(n: ast.Note) -> ast.Note:
    """A note whose position and arguments have spans on its own line (a shared one
    copied, see ``ast.Note.origin``)."""
    if n.origin is None:
        return n
    assert n.span is not None  # a shared note is read with its span
    return _moved(n, n.span.line)  # type: ignore[return-value]


class SharedArgs(Mapping[str | None, ast.Arg]):
    """What a later note may carry from a shared note: its arguments by key, each with
    its span on the shared note's line, copied only when one is carried."""

    __slots__ = ("note", "owned")

    def __init__(self, note: ast.Note) -> None:
        self.note = note
        self.owned: dict[str | None, ast.Arg] | None = None

    def __getitem__(self, key: str | None) -> ast.Arg:
        if self.owned is None:
            self.owned = {a.key: a for a in own(self.note).args}
        return self.owned[key]

    def __iter__(self):
        return (a.key for a in self.note.args)

    def __len__(self) -> int:
        return len(self.note.args)

    def __contains__(self, key) -> bool:
        return any(a.key == key for a in self.note.args)


_NOT_READ = object()  # a line read_line turned down, in split's memo


def split(file: str, text: str) -> Split:
    """Read every line this module can; what is left keeps its line numbers for lark."""
    fast: list[tuple[int, ast.Note | ast.Rest]] = []
    pieces: list[str] = []  # the text for lark: slow runs, and a newline per fast line
    pos, line, n = 0, 1, len(text)
    slow_from = 0  # where the current run of lines left to lark began
    depth, joined = 0, False  # open braces; the line continues the previous one
    match_blank, search = _BLANK.match, _SCAN.search
    numbers: dict[str, tuple[float, str]] = {}
    # A generated score repeats a few line texts many times: each text is read once,
    # and its node copied onto every later line that holds the same text.
    seen: dict[str, object] = {}
    find = text.find
    while pos < n:
        if depth == 0 and not joined:
            blank = match_blank(text, pos)
            read = None
            if not blank:
                eol = find("\n", pos)
                end = n if eol < 0 else eol + 1
                key = text[pos:end]
                known = seen.get(key)
                if known is None:
                    read = read_line(file, text, pos, line, numbers)
                    seen[key] = read[0] if read is not None and read[1] == end else _NOT_READ
                elif type(known) is ast.Note:
                    read = (_shared(known, line), end)
                elif known is not _NOT_READ:
                    read = (_moved(known, line), end)  # type: ignore[arg-type]
            if blank or read:
                pieces.append(text[slow_from:pos])
                if read:
                    fast.append((line, read[0]))
                    pos = read[1]
                else:
                    pos = blank.end()  # type: ignore[union-attr]  # blank is set here
                if text.endswith("\n", 0, pos):
                    pieces.append("\n")
                    line += 1
                slow_from = pos
                continue
        # A line for lark: follow what it opens and closes, to its end.
        while (token := search(text, pos)) is not None:
            kind, pos = token.group(), token.end()
            if kind == "\n":
                line += 1
                joined = text.endswith(("\\\n", "\\\r\n"), 0, pos)
                break
            if kind == "{":
                depth += 1
            elif kind == "}":
                depth -= 1
            else:
                line += kind.count("\n")  # a block comment over several lines
        else:
            pos = n
    pieces.append(text[slow_from:])
    return Split(fast, "".join(pieces))


def merge(fast: list[tuple[int, ast.Note | ast.Rest]], slow: list) -> list:
    """Both readings' statements by the line each starts on (a line holds one statement)."""
    if not slow:
        return [node for _, node in fast]
    keyed = [(node.span.line, node) for node in slow]
    keyed.extend(fast)
    keyed.sort(key=lambda item: item[0])
    return [node for _, node in keyed]
