"""STL text syntax: printing, parsing, round trips, precedence and error reporting."""

from __future__ import annotations

import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ablate.stl import (
    Always,
    And,
    Box,
    Circle,
    Cube,
    Eventually,
    Not,
    Or,
    Sphere,
    STLSyntaxError,
    TrueF,
    Until,
    parse,
)
from ablate.stl.formula import MAX_BOUND, MAX_NUMBER
from ablate.stl.parser import MAX_NESTING

A = Circle(0, 0, 1)
B = Box(1, 1, 2)
C = Circle(-1, 2, 0.5)
D = Box(3, -3, 1)
a, b, c, d = "circle(0, 0, 1)", "box(1, 1, 2)", "circle(-1, 2, 0.5)", "box(3, -3, 1)"


# ----------------------------------------------------------------------------- round trips

EXAMPLE = (
    "F[0,20] circle(1, 2, 0.5) & G[0,63] !box(0, 0, 1) & (!circle(3, 3, 1)) U[0,63] "
    "circle(-2, 1, 0.6)"
)


def test_example_parses_to_expected_tree_and_round_trips():
    f = parse(EXAMPLE)
    assert f == And(
        (
            Eventually(0, 20, Circle(1, 2, 0.5)),
            Always(0, 63, Not(Box(0, 0, 1))),
            Until(0, 63, Not(Circle(3, 3, 1)), Circle(-2, 1, 0.6)),
        )
    )
    assert parse(str(f)) == f
    # printing is canonical: printing the re-parsed tree gives the same text
    assert str(parse(str(f))) == str(f)


HANDWRITTEN = [
    "true",
    "!true",
    a,
    "sphere(1, 2, 3, 0.5)",
    "cube(-1, 0, 2.5, 4)",
    f"!{a}",
    f"!!{a}",
    f"{a} & {b}",
    f"{a} | {b} | {c}",
    f"{a} & {b} & {c} & {d}",
    f"({a} & {b}) & {c}",
    f"{a} & ({b} & {c})",
    f"({a} | {b}) | {c}",
    f"{a} | ({b} | {c})",
    f"({a} | {b}) & {c}",
    f"{a} | {b} & {c}",
    f"F[0,5] {a}",
    f"G[3,3] {a}",
    f"F[0,5] G[1,2] {a}",
    f"G[0,10] F[2,4] !{a}",
    f"F[0,5] ({a} & {b})",
    f"!({a} | {b})",
    f"!F[1,2] {a}",
    f"{a} U[0,3] {b}",
    f"!{a} U[0,3] {b}",
    f"({a} U[0,3] {b}) U[1,2] {c}",
    f"{a} U[0,3] ({b} U[1,2] {c})",
    f"!({a} U[0,3] {b})",
    f"F[0,4] ({a} U[0,3] {b})",
    f"{a} U[2,9] {b} & {c} U[0,1] {d}",
    f"({a} & {b}) U[0,3] ({c} | {d})",
    f"F[0,2] {a} U[0,3] G[1,1] {b}",
    f"true U[0,3] {a}",
    f"G[0,100] ({a} | F[0,3] ({b} & !{c}) | {d} U[5,50] true)",
]


@pytest.mark.parametrize("text", HANDWRITTEN)
def test_handwritten_round_trip(text):
    f = parse(text)
    assert parse(str(f)) == f
    assert str(parse(str(f))) == str(f)


def test_canonical_text_prints_as_written():
    # these are already in canonical form, so printing gives back the exact text
    for text in [EXAMPLE.replace("(!circle(3, 3, 1))", "!circle(3, 3, 1)"), *HANDWRITTEN]:
        assert str(parse(text)) == text, text


def test_parenthesised_same_operator_keeps_structure():
    assert parse(f"({a} & {b}) & {c}") == And((And((A, B)), C))
    assert parse(f"{a} & ({b} & {c})") == And((A, And((B, C))))
    assert parse(f"{a} & {b} & {c}") == And((A, B, C))
    assert parse(f"({a} | {b}) | {c}") == Or((Or((A, B)), C))
    assert parse(f"{a} | {b} | {c}") == Or((A, B, C))
    # and the printer keeps the parentheses that make the difference
    assert str(And((And((A, B)), C))) == f"({a} & {b}) & {c}"
    assert str(And((A, B, C))) == f"{a} & {b} & {c}"
    assert And((And((A, B)), C)) != And((A, B, C))


def test_redundant_parentheses_vanish():
    assert parse(f"(({a}))") == A
    assert parse(f"!({a})") == Not(A)
    assert parse(f"F[0,1] ({a})") == Eventually(0, 1, A)
    assert str(parse(f"({a}) & (!{b})")) == f"{a} & !{b}"


# ----------------------------------------------------------------------------- precedence


def test_or_looser_than_and():
    assert parse(f"{a} | {b} & {c}") == Or((A, And((B, C))))
    assert parse(f"{a} & {b} | {c}") == Or((And((A, B)), C))
    assert parse(f"{a} & {b} | {c} & {d}") == Or((And((A, B)), And((C, D))))


def test_and_looser_than_until():
    assert parse(f"{a} & {b} U[0,3] {c}") == And((A, Until(0, 3, B, C)))
    assert parse(f"{a} U[0,3] {b} & {c}") == And((Until(0, 3, A, B), C))
    assert parse(f"{a} U[0,3] {b} | {c}") == Or((Until(0, 3, A, B), C))


def test_until_looser_than_prefix():
    assert parse(f"!{a} U[0,3] {b}") == Until(0, 3, Not(A), B)
    assert parse(f"F[0,2] {a} U[0,3] {b}") == Until(0, 3, Eventually(0, 2, A), B)
    assert parse(f"G[1,2] {a} U[0,3] {b}") == Until(0, 3, Always(1, 2, A), B)
    assert parse(f"{a} U[0,3] !{b}") == Until(0, 3, A, Not(B))
    assert parse(f"{a} U[0,3] F[1,4] {b}") == Until(0, 3, A, Eventually(1, 4, B))
    assert parse(f"!F[0,1] G[2,3] {a}") == Not(Eventually(0, 1, Always(2, 3, A)))


def test_printer_parenthesises_by_precedence():
    assert str(Not(And((A, B)))) == f"!({a} & {b})"
    assert str(Eventually(0, 2, Until(0, 3, A, B))) == f"F[0,2] ({a} U[0,3] {b})"
    assert str(Until(0, 3, Not(A), B)) == f"!{a} U[0,3] {b}"
    assert str(Until(0, 3, Or((A, B)), C)) == f"({a} | {b}) U[0,3] {c}"
    assert str(And((Or((A, B)), C))) == f"({a} | {b}) & {c}"
    assert str(Or((And((A, B)), C))) == f"{a} & {b} | {c}"


# ----------------------------------------------------------------------------- lexical


def test_whitespace_tolerance():
    expected = Until(2, 5, Eventually(0, 3, Not(Circle(1, 2, 0.5))), Box(0, 0, 1))
    for text in [
        "F[0,3]!circle(1,2,0.5)U[2,5]box(0,0,1)",
        "  F [ 0 , 3 ] ! circle ( 1 , 2 , 0.5 )  U [ 2 , 5 ]  box ( 0 , 0 , 1 )  ",
        "\tF[0,3]\n!circle(1,\t2,\n0.5)\nU[2,5]\r\nbox(0, 0, 1)\n",
    ]:
        assert parse(text) == expected, repr(text)


def test_integers_print_without_point_zero():
    assert str(Circle(1.0, -2.0, 3.0)) == "circle(1, -2, 3)"
    assert str(Box(0, 0, 10)) == "box(0, 0, 10)"
    assert str(Sphere(1, 2, 3, 4)) == "sphere(1, 2, 3, 4)"
    assert str(Cube(-0.0, 0, 0, 2)) == "cube(0, 0, 0, 2)"
    assert str(Circle(1.5, 2, 1)) == "circle(1.5, 2, 1)"
    assert str(Eventually(0, 20, Circle(1, 2, 0.5))) == "F[0,20] circle(1, 2, 0.5)"


@pytest.mark.parametrize(
    "value", [0.1, 1e-7, -3.25, 1 / 3, 2.0 ** -40, 123456.789, -1e-300, 1e20, 0.30000000000000004]
)
def test_floats_round_trip_exactly(value):
    size = abs(value) if value != 0 else 1.0
    for atom in (Circle(value, -value, size), Sphere(0.5, value, 2, size), Box(value, 1, size)):
        back = parse(str(atom))
        assert back == atom
        assert back.center == atom.center and back.size == atom.size  # bit-exact floats


def test_number_forms_accepted():
    assert parse("circle(+1, -2., .5)") == Circle(1, -2, 0.5)
    assert parse("circle(1e0, 2E1, 5e-1)") == Circle(1, 20, 0.5)
    assert parse("F[+2,03] true") == Eventually(2, 3, TrueF())


# hypothesis: random trees print and parse back to themselves

# any float an atom takes (within float32's range, MAX_NUMBER), subnormals too
_coord = st.floats(min_value=-MAX_NUMBER, max_value=MAX_NUMBER)
_size = st.floats(min_value=0.0, exclude_min=True, max_value=MAX_NUMBER)
_atoms = st.one_of(
    st.just(TrueF()),
    st.builds(Circle, _coord, _coord, _size),
    st.builds(Box, _coord, _coord, _size),
    st.builds(Sphere, _coord, _coord, _coord, _size),
    st.builds(Cube, _coord, _coord, _coord, _size),
)


@st.composite
def _interval(draw):
    lo = draw(st.integers(0, 50))
    return lo, lo + draw(st.integers(0, 50))


def _extend(children):
    args = st.lists(children, min_size=2, max_size=4).map(tuple)
    return st.one_of(
        st.builds(Not, children),
        st.builds(And, args),
        st.builds(Or, args),
        st.builds(lambda iv, ch: Eventually(*iv, ch), _interval(), children),
        st.builds(lambda iv, ch: Always(*iv, ch), _interval(), children),
        st.builds(lambda iv, l, r: Until(*iv, l, r), _interval(), children, children),
    )


_formulas = st.recursive(_atoms, _extend, max_leaves=12)


@settings(max_examples=300, deadline=None)
@given(_formulas)
def test_random_trees_round_trip(f):
    text = str(f)
    assert parse(text) == f
    assert str(parse(text)) == text


# ----------------------------------------------------------------------------- errors


def _check_error(text: str, column: int, reason: str | None = None) -> STLSyntaxError:
    with pytest.raises(ValueError) as info:
        parse(text)
    err = info.value
    assert isinstance(err, STLSyntaxError)
    assert err.column == column, (err.column, str(err))
    msg = str(err)
    # the message names the column (1-based for people) ...
    m = re.search(r"at column (\d+)", msg)
    assert m and int(m.group(1)) == column + 1, msg
    # ... and shows the text with a caret under the offending character
    text_line, caret_line = msg.splitlines()[-2:]
    if len(text) <= 72:
        assert text_line == "  " + text
        assert caret_line.rstrip() == "  " + " " * column + "^"
    else:  # long text: an excerpt around the column, the caret still under the character
        assert len(text_line) < 90 and caret_line.rstrip().endswith("^")
        if column < len(text):
            assert text_line[len(caret_line.rstrip()) - 1] == text[column]
    if reason is not None:
        assert re.search(reason, msg), msg
    return err


def test_error_missing_comma_in_atom():
    #            0123456789
    _check_error("circle(1 2, 0.5)", 9, "expected ',' or '\\)'")


def test_error_unknown_word():
    err = _check_error("F[0,2] blob(1, 2, 3)", 7, "expected a formula")
    assert "'blob'" in str(err)


def test_error_unknown_operator_letter():
    _check_error(f"X[0,2] {a}", 0, "expected a formula")


def test_error_unclosed_paren():
    text = f"({a} & {b}"
    _check_error(text, len(text), "expected '\\)'.*end of input")


def test_error_unclosed_atom_paren():
    _check_error("circle(1, 2, 0.5", 16, "end of input")


def test_error_trailing_garbage():
    _check_error(f"{a} {b}", len(a) + 1, "expected '&', '\\|', 'U\\[a,b\\]' or end of input")
    _check_error(f"{a})", len(a))


def test_error_interval_a_greater_than_b():
    err = _check_error(f"F[5,2] {a}", 1, "empty")
    assert "[5,2]" in str(err)
    _check_error(f"{a} U[9,3] {b}", len(a) + 2, "empty")


def test_error_negative_bound():
    _check_error(f"F[-1,2] {a}", 2, "negative")
    _check_error(f"G[0,-2] {a}", 4, "negative")


def test_error_non_integer_bound():
    _check_error(f"F[0,2.5] {a}", 4, "not an integer")
    _check_error(f"F[1e1,20] {a}", 2, "not an integer")
    _check_error(f"F[x,2] {a}", 2, "integer time bound")


def test_error_non_positive_size():
    _check_error("F[0,1] circle(0, 0, -1)", 7, "positive")
    _check_error("F[0,1] circle(0, 0, 0)", 7, "positive")
    _check_error("!box(0, 0, 0)", 1, "positive")
    _check_error("sphere(0, 0, 0, -2)", 0, "positive")


def test_error_wrong_number_of_atom_args():
    _check_error("!box(0, 0)", 1, r"box takes 3 numbers \(x, y, side\), got 2")
    _check_error(f"{a} & circle(1, 2, 3, 4)", len(a) + 3, "circle takes 3 numbers")
    _check_error("sphere(1, 2, 3)", 0, r"sphere takes 4 numbers \(x, y, z, r\), got 3")


def test_error_atom_without_args():
    _check_error("circle", 6, "expected '\\(' after circle")
    _check_error("circle()", 7, "expected a number")


def test_error_chained_until():
    text = f"{a} U[0,1] {b} U[0,1] {c}"
    _check_error(text, text.index("U", text.index("U") + 1), "not associative")
    # with parentheses both groupings are fine
    assert parse(f"({a} U[0,1] {b}) U[0,1] {c}") == Until(0, 1, Until(0, 1, A, B), C)
    assert parse(f"{a} U[0,1] ({b} U[0,1] {c})") == Until(0, 1, A, Until(0, 1, B, C))


def test_error_empty_input():
    _check_error("", 0, "end of input")


def test_error_bad_character():
    _check_error(f"{a} & $", len(a) + 3, "unexpected character '\\$'")
    _check_error("  @", 2, "unexpected character '@'")


def test_error_missing_interval():
    _check_error(f"F {a}", 2, "'\\[' to open a time interval")
    _check_error(f"F[0 2] {a}", 4, "','")
    _check_error(f"F[0,2 {a}", 6, "'\\]'")


def test_error_dangling_operator():
    _check_error(f"{a} &", len(a) + 2, "end of input")
    _check_error("!", 1, "end of input")


@pytest.mark.parametrize("digit", ["٢", "２", "२", "𝟐", "৩"])
def test_error_non_ascii_digits(digit):
    # str.isdigit and float() accept these; the syntax takes ASCII digits only
    _check_error(f"F[0,{digit}0] {a}", 4, f"unexpected character '{digit}'")
    _check_error(f"circle(1, {digit}, 0.5)", 10, "unexpected character")
    _check_error(f"circle(1, 2, 0.{digit})", 15, "unexpected character")


def test_error_non_ascii_letters_and_spaces_in_words():
    _check_error("circlé(0, 0, 1)", 5, "unexpected character 'é'")
    _check_error(f"{a} \u2227 {b}", len(a) + 1, "unexpected character")  # a logical-and sign


def test_error_numbers_beyond_float32_range():
    _check_error("circle(1e400, 0, 1)", 7, "number 1e400 is too large")
    _check_error("box(0, -4e38, 1)", 7, "too large")
    _check_error("sphere(0, 0, 0, " + "9" * 500 + ")", 16, "too large")
    assert parse(f"circle({MAX_NUMBER!r}, 0, 1)") == Circle(MAX_NUMBER, 0, 1)
    with pytest.raises(ValueError, match="finite"):
        Circle(1e39, 0, 1)
    with pytest.raises(ValueError, match="positive and finite"):
        Box(0, 0, 1e39)


def test_error_time_bounds_too_large():
    _check_error(f"F[0,{MAX_BOUND + 1}] {a}", 4, f"too large \\(at most {MAX_BOUND}\\)")
    # more digits than int() converts (4300) is still a located syntax error
    err = _check_error(f"G[0,{'9' * 5000}] {a}", 4, "too large")
    assert len(err.reason) < 200
    assert parse(f"F[0,{'0' * 5000}7] {a}") == Eventually(0, 7, A)
    assert parse(f"F[0,{MAX_BOUND}] {a}") == Eventually(0, MAX_BOUND, A)
    with pytest.raises(ValueError, match="at most"):
        Until(0, MAX_BOUND + 1, A, B)


def test_error_nesting_deeper_than_the_limit():
    ok = "!(" * (MAX_NESTING // 2) + a + ")" * (MAX_NESTING // 2)
    assert parse(ok).depth == MAX_NESTING // 2 + 1
    text = "!" + ok
    _check_error(text, MAX_NESTING, f"nesting deeper than {MAX_NESTING}")  # at the 101st opener
    _check_error("F[0,1] " * MAX_NESTING + f"G[0,1] {a}", 7 * MAX_NESTING, "nesting deeper")


def test_error_display_of_multiline_and_long_text():
    text = f"{a} &\n\t{b} $"
    with pytest.raises(STLSyntaxError) as info:
        parse(text)
    lines = str(info.value).splitlines()
    assert len(lines) == 3 and lines[1] == "  " + text.replace("\n", " ").replace("\t", " ")
    assert lines[2] == "  " + " " * text.index("$") + "^"
    long = " & ".join([a] * 40) + " & circle(1, 2 3)"
    with pytest.raises(STLSyntaxError) as info:
        parse(long)
    column = long.rindex("3")
    assert info.value.column == column and f"at column {column + 1}" in str(info.value)
    _, shown, caret = str(info.value).splitlines()
    assert len(shown) < 90 and shown[len(caret) - 1] == "3" and shown.startswith("  ...")


def test_parse_rejects_non_string():
    with pytest.raises(TypeError):
        parse(b"true")


# ----------------------------------------------------------------------------- constructors


def test_constructors_reject_bad_intervals():
    with pytest.raises(ValueError, match="a > b"):
        Eventually(5, 2, A)
    with pytest.raises(ValueError, match="a > b"):
        Always(3, 1, A)
    with pytest.raises(ValueError, match="a > b"):
        Until(4, 0, A, B)
    with pytest.raises(ValueError, match="negative"):
        Eventually(-1, 2, A)
    with pytest.raises(ValueError, match="integer"):
        Always(0, 2.5, A)
    with pytest.raises(ValueError, match="integer"):
        Until(True, 3, A, B)


def test_constructors_reject_short_nary():
    with pytest.raises(ValueError, match="at least 2"):
        And((A,))
    with pytest.raises(ValueError, match="at least 2"):
        Or(())
    assert And([A, B]).args == (A, B)  # a list becomes a tuple (hashable)
    hash(And([A, B]))


def test_constructors_reject_bad_atoms():
    with pytest.raises(ValueError, match="positive"):
        Circle(0, 0, 0)
    with pytest.raises(ValueError, match="positive"):
        Cube(0, 0, 0, -1)
    with pytest.raises(ValueError, match="finite"):
        Box(float("nan"), 0, 1)
    with pytest.raises(ValueError, match="positive"):
        Sphere(0, 0, 0, float("inf"))
