"""Hostile STL text and trajectory files: ``parse`` returns a formula that round-trips and can
be printed, evaluated and encoded, or raises a located ``STLSyntaxError`` with a one-line
reason; ``ablate stl`` answers bad input with exit status 2 and one line, never a traceback."""

from __future__ import annotations

import time

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ablate.cli import main
from ablate.stl import STLSyntaxError, parse
from ablate.stl.encode import graph, sequence, tree
from ablate.stl.parser import MAX_NESTING
from ablate.stl.templates import TEMPLATES, SceneConfig, sample_template

POS = torch.linspace(-2, 2, 2 * 9 * 3, dtype=torch.float64).view(2, 9, 3)  # (B, L, d = 3)
SEEDED = [str(sample_template(t, SceneConfig(), np.random.default_rng(s)).formula)
          for t in TEMPLATES for s in range(3)]
VALID = [*SEEDED, "true", "!sphere(1, 2, 3, 0.5) U[0,3] cube(-1, 0, 2.5, 4)", "F[0,2] (box(0, 0, 1) | true)"]
# characters a mutation inserts: the syntax's own, numbers' parts, and lookalikes from elsewhere
ODD = list("!()[],&|FGU.e+-0123456789 \t\n") + ["٢", "２", "१", "²", "é", "\x00", "\u00a0", "\u3000",
                                                  "\ud800", "𝟘", "ℯ", "1e400", "9" * 40, "-0", "nan",
                                                  "inf", "circle(", "box(", "true", "(" * 120]


def check_text(text: str) -> None:
    """parse(text) either gives a formula that round-trips, prints, evaluates and encodes, or
    raises STLSyntaxError / ValueError with a one-line reason; any other exception fails."""
    try:
        f = parse(text)
    except STLSyntaxError as exc:
        assert "\n" not in exc.reason, exc.reason
        assert len(str(exc).splitlines()) == 3, str(exc)  # reason, text, caret
        assert 0 <= exc.column <= len(text)
        return
    except ValueError as exc:
        assert "\n" not in str(exc), str(exc)
        return
    assert parse(str(f)) == f
    accepted(f)


def accepted(f) -> None:
    """Everything downstream of the parser works on ``f``, without RecursionError."""
    assert parse(str(f)) == f and hash(f) == hash(parse(str(f)))
    assert f.depth >= 1 and f.horizon >= 1 and f.num_nodes >= 1
    for tau in (None, 5.0):
        rho = f.robustness(POS, tau=tau)
        assert rho.shape == (2,) and not rho.isnan().any()
    t = tree(f)
    assert t.num_nodes == f.num_nodes and torch.isfinite(t.x).all()
    assert torch.isfinite(sequence(f)).all()
    assert graph(f).num_nodes == f.num_nodes


# ----------------------------------------------------------------------------- properties


@settings(max_examples=150, deadline=None)
@given(st.text(max_size=60))
def test_random_text_parses_or_fails_cleanly(text):
    check_text(text)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.sampled_from(ODD), max_size=16).map("".join))
def test_random_stl_like_text_parses_or_fails_cleanly(text):
    check_text(text)


@st.composite
def mutated(draw):
    """A valid formula's text with a few characters deleted, replaced or inserted."""
    text = draw(st.sampled_from(VALID))
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(text)))
        piece = draw(st.sampled_from(ODD))
        op = draw(st.sampled_from(["insert", "replace", "delete"]))
        if op == "insert":
            text = text[:i] + piece + text[i:]
        elif op == "replace":
            text = text[:i] + piece + text[i + 1:]
        else:
            text = text[:i] + text[i + 1:]
    return text


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_templates_parse_or_fail_cleanly(text):
    check_text(text)


_number = st.one_of(
    st.integers(-(10**30), 10**30).map(str),
    st.floats(allow_nan=False).map(repr),  # inf too
    st.from_regex(r"\A[+-]?[0-9]{0,400}(\.[0-9]{0,3})?([eE][+-]?[0-9]{1,5})?\Z"),
)


@settings(max_examples=150, deadline=None)
@given(_number, _number, _number, _number)
def test_odd_numbers_in_bounds_and_atoms_parse_or_fail_cleanly(a, b, x, r):
    check_text(f"F[{a},{b}] circle({x}, 0, {r})")
    check_text(f"G[0,{b}] box({x}, {x}, {r}) U[{a},{b}] true")


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 3 * MAX_NESTING), st.sampled_from(["!(", "(", "!", "F[0,1] ", "G[2,3] (", "(true U[0,2] "]))
def test_any_nesting_depth_parses_or_fails_cleanly(depth, opener):
    closer = ")" * opener.count("(")
    check_text(opener * depth + "circle(0, 0, 1)" + closer * depth)


# ----------------------------------------------------------------------------- deep nesting

DEEPEST = {  # MAX_NESTING levels of each kind of nesting the grammar has
    "not-paren": "!(" * (MAX_NESTING // 2) + "box(0, 0, 1)" + ")" * (MAX_NESTING // 2),
    "parens": "(" * MAX_NESTING + "circle(0, 0, 1)" + ")" * MAX_NESTING,
    "nots": "!" * MAX_NESTING + "circle(0, 0, 1)",
    "temporal": "F[0,1] G[0,2] " * (MAX_NESTING // 2) + "circle(0, 0, 1)",
    "until": "(true U[0,2] " * MAX_NESTING + "circle(0, 0, 1)" + ")" * MAX_NESTING,
    "and-or": "(box(0, 0, 1) & (circle(0, 0, 1) | " * (MAX_NESTING // 2) + "true" + "))" * (MAX_NESTING // 2),
    "huge-windows": "F[0,1000000000000] (" * (MAX_NESTING // 2) + "circle(0, 0, 1)" + ")" * (MAX_NESTING // 2),
}


@pytest.mark.parametrize("name", sorted(DEEPEST))
def test_deepest_accepted_nesting_prints_evaluates_and_encodes(name):
    f = parse(DEEPEST[name])
    assert f.depth >= (1 if name == "parens" else MAX_NESTING // 2)  # parentheses alone add no node
    accepted(f)


@pytest.mark.parametrize("name", sorted(DEEPEST))
def test_one_level_deeper_is_a_located_error(name):
    text = DEEPEST[name]
    deeper = ("!" + text) if name != "parens" else "(" + text + ")"
    with pytest.raises(STLSyntaxError, match=f"nesting deeper than {MAX_NESTING}") as info:
        parse(deeper)
    assert 0 <= info.value.column < len(deeper)
    assert deeper[info.value.column] in "!(FG"


def test_very_deep_nesting_fails_fast_without_recursion_error():
    start = time.perf_counter()
    for text in ["!(" * 200 + "true" + ")" * 200, "(" * 20_000 + "true", "!" * 20_000 + "true"]:
        with pytest.raises(STLSyntaxError, match="nesting deeper"):
            parse(text)
    assert time.perf_counter() - start < 5


def test_long_flat_text_parses_quickly():
    text = " & ".join(f"circle({i}, 0, 1)" for i in range(1000))
    start = time.perf_counter()
    f = parse(text)
    assert len(f.args) == 1000 and parse(str(f)) == f
    with pytest.raises(STLSyntaxError, match="unexpected character '\\$' at column"):
        parse(text + " & $")
    assert time.perf_counter() - start < 5


# ----------------------------------------------------------------------------- CLI


def _one_line_error(capsys, argv, *needles) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("ablate stl: error: "), err
    assert "Traceback" not in captured.err
    for needle in needles:
        assert needle in err, err
    return err


def _save(path, array) -> str:
    np.save(path, array)
    return str(path)


BAD_FILES = {
    "folder": (lambda p: (p.mkdir(), str(p))[1], "is a folder"),
    "missing": (lambda p: str(p), "no such file"),
    "empty-file": (lambda p: (p.write_bytes(b""), str(p))[1], "not a .npy file"),
    "text": (lambda p: (p.write_text("1 2\n3 4\n"), str(p))[1], "not a .npy file"),
    "npz": (lambda p: (np.savez(p, a=np.zeros((3, 2))), str(p) + ".npz")[1], "zip archive"),
    "truncated": (lambda p: (np.save(p, np.zeros((4, 5, 2))), p.write_bytes(p.read_bytes()[:-30]),
                             str(p))[2], "not a plain .npy array"),
    "header-only": (lambda p: (np.save(p, np.zeros((4, 5, 2))), p.write_bytes(p.read_bytes()[:40]),
                               str(p))[2], "not a plain .npy array"),
    "object": (lambda p: (np.save(p, np.array([[1, "a"]], dtype=object), allow_pickle=True), str(p))[1],
               "not a plain .npy array"),
    "1-d": (lambda p: _save(p, np.zeros(5)), "(L, d) or (B, L, d), got (5,)"),
    "4-d": (lambda p: _save(p, np.zeros((1, 2, 3, 2))), "got (1, 2, 3, 2)"),
    "no-steps": (lambda p: _save(p, np.zeros((3, 0, 2))), "empty array of shape (3, 0, 2)"),
    "no-trajectories": (lambda p: _save(p, np.zeros((0, 4, 2))), "empty array"),
    "complex": (lambda p: _save(p, np.zeros((4, 2), dtype=complex)), "dtype complex128"),
    "bool": (lambda p: _save(p, np.zeros((4, 2), dtype=bool)), "dtype bool"),
    "strings": (lambda p: _save(p, np.array([["1", "2"]])), "dtype <U1"),
    "nan": (lambda p: _save(p, np.array([[0.0, 0.0], [1.0, np.nan]])),
            "found nan at index (1, 1) (step 1, coordinate 1)"),
    "inf": (lambda p: _save(p, np.array([[[0.0, 0.0]], [[np.inf, 0.0]]])),
            "found inf at index (1, 0, 0) (trajectory 1, step 0, coordinate 0)"),
    "1-d positions": (lambda p: _save(p, np.zeros((4, 1))), "need 2 coordinates per step, the trajectories have 1"),
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_rho_on_a_bad_file_is_one_line_naming_the_file(name, tmp_path, capsys):
    make, needle = BAD_FILES[name]
    path = make(tmp_path / "traj.npy")
    err = _one_line_error(capsys, ["stl", "rho", "F[0,3] circle(0, 0, 1)", path], needle)
    assert path in err


@pytest.mark.parametrize("tau", ["nan", "inf", "0", "-1"])
def test_rho_refuses_a_bad_temperature(tau, tmp_path, capsys):
    path = _save(tmp_path / "traj.npy", np.zeros((4, 2)))
    _one_line_error(capsys, ["stl", "rho", "F[0,3] circle(0, 0, 1)", path, "--tau", tau], "tau=")


def test_rho_on_good_files_still_works(tmp_path, capsys):
    path = _save(tmp_path / "traj.npy", np.zeros((3, 4, 2), dtype=np.float32))
    assert main(["stl", "rho", "F[0,1000000000000] circle(0, 0, 1)", path]) == 0
    out = capsys.readouterr().out
    assert "satisfied: 3/3" in out
    path = _save(tmp_path / "ints.npy", np.zeros((4, 2), dtype=np.int16))
    assert main(["stl", "rho", "G[0,3] circle(0, 0, 1)", path]) == 0
    assert "satisfied: 1/1" in capsys.readouterr().out


@pytest.mark.parametrize("text", ["!(" * 300 + "true" + ")" * 300, "F[0,٢٠] circle(0, 0, 1)",
                                  "circle(1e400, 0, 1)", "F[0,1e12] true", "F[0," + "9" * 5000 + "] true",
                                  "circle(0,\n0, 1) & $"])
def test_show_and_rho_on_hostile_text_exit_2_with_a_located_message(text, tmp_path, capsys):
    path = _save(tmp_path / "traj.npy", np.zeros((4, 2)))
    for argv in (["stl", "show", text], ["stl", "rho", text, path]):
        assert main(argv) == 2
        captured = capsys.readouterr()
        assert "Traceback" not in captured.err
        reason, shown, caret = captured.err.rstrip("\n").splitlines()
        assert reason.startswith("ablate stl: error: ") and " at column " in reason
        assert caret.strip() == "^" and len(shown) <= 90
