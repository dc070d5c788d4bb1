"""The error root: the file:line:col header, the source line with a caret, ordering."""

import pytest

from drumc.errors import DrumcError, ErrorList, Span, in_source_order, raise_collected

TEXT = "tempo 72\ni 1:1 gravity_f stretch=2\n"


def test_format_names_the_place_and_underlines_the_span():
    error = DrumcError("unknown stroke", Span("a.drum", 2, 7, 2, 16, text=TEXT), hint="did you?")
    assert error.format().splitlines() == [
        "a.drum:2:7: error: unknown stroke",
        "    i 1:1 gravity_f stretch=2",
        "          ^^^^^^^^^",
        "  hint: did you?",
    ]


def test_an_error_without_a_span_is_one_line():
    assert DrumcError("no such file").format() == "error: no such file"


def test_errors_sort_by_file_then_line_and_column_own_file_first():
    def at(file, line, col):
        return DrumcError(f"{file}:{line}:{col}", Span(file, line, col, text=TEXT))

    errors = [at("a.drum", 2, 5), at("inc.orc", 1, 1), at("a.drum", 1, 9), DrumcError("x")]
    ordered = [e.message for e in in_source_order(errors, "a.drum")]
    assert ordered == ["x", "a.drum:1:9", "a.drum:2:5", "inc.orc:1:1"]


def test_raise_collected_raises_one_error_alone_and_several_together():
    raise_collected([])
    one = DrumcError("one")
    with pytest.raises(DrumcError) as info:
        raise_collected([one])
    assert info.value is one
    with pytest.raises(ErrorList) as info:
        raise_collected([one, DrumcError("two")])
    assert info.value.format().splitlines() == ["error: one", "error: two", "2 errors"]
