"""Recursive-descent parser for the STL text syntax (see :mod:`ablate.stl.formula`).

Grammar, loose to tight::

    or     := and ('|' and)*
    and    := until ('&' until)*
    until  := prefix ('U' interval prefix)?        # non-associative
    prefix := '!' prefix | ('F' | 'G') interval prefix | primary
    primary:= '(' or ')' | 'true' | ATOM '(' number (',' number)* ')'
    interval := '[' int ',' int ']'

Hostile text is refused with a located :class:`STLSyntaxError`, never another exception:
numbers are ASCII only (digits, sign, '.', 'e'), at most ``MAX_NUMBER`` in magnitude, and
time bounds at most ``MAX_BOUND``; parentheses and prefix operators nest at most
``MAX_NESTING`` deep, so printing, evaluating and encoding whatever parses stays far from
Python's recursion limit.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ablate.stl.formula import (
    ATOMS,
    MAX_BOUND,
    MAX_NUMBER,
    Always,
    And,
    Eventually,
    Formula,
    Not,
    Or,
    TrueF,
    Until,
)

# re.ASCII: Python's \d and \w also match other scripts' digits and letters ('٢' is a \d).
_TOKEN = re.compile(
    r"(?P<num>[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)|(?P<word>[A-Za-z_]\w*)"
    r"|(?P<sym>[()\[\],!&|])",
    re.ASCII,
)
_SPACE = re.compile(r"\s*")

#: deepest nesting of parentheses and prefix operators (``!``, ``F``, ``G``) accepted
MAX_NESTING = 100
_SHOWN = 72  # longest text shown whole under an error; longer text is cut around the column


def _short(value: str, limit: int = 24) -> str:
    """A token's text for an error message, cut to ``limit`` characters."""
    return value if len(value) <= limit else value[: limit - 3] + "..."


def _excerpt(text: str, column: int) -> tuple[str, int]:
    """The part of ``text`` shown under an error and the caret's offset in it. Characters
    that would break the line (newlines, tabs, other non-printables) show as spaces."""
    if len(text) > _SHOWN:
        lo = max(0, min(column - _SHOWN // 2, len(text) - _SHOWN))
        hi = lo + _SHOWN
        head, tail = ("..." if lo else ""), ("..." if hi < len(text) else "")
        text, column = head + text[lo:hi] + tail, column - lo + len(head)
    return "".join(c if c.isprintable() else " " for c in text), column


class STLSyntaxError(ValueError):
    """Malformed STL text; the message shows the column and a caret under it."""

    def __init__(self, text: str, column: int, message: str) -> None:
        self.text, self.column, self.reason = text, column, message
        shown, offset = _excerpt(text, column)
        super().__init__(f"{message} at column {column + 1}:\n  {shown}\n  {' ' * offset}^")


@dataclass(frozen=True)
class _Tok:
    kind: str  # 'num', 'word', 'sym' or 'end'
    value: str
    col: int


def _tokenize(text: str) -> list[_Tok]:
    tokens, i = [], 0
    while True:
        i = _SPACE.match(text, i).end()
        if i == len(text):
            break
        m = _TOKEN.match(text, i)
        if m is None:
            raise STLSyntaxError(text, i, f"unexpected character {text[i]!r}")
        kind = m.lastgroup
        tokens.append(_Tok(kind, m.group(kind), i))
        i = m.end()
    tokens.append(_Tok("end", "", len(text)))
    return tokens


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.toks = _tokenize(text)
        self.i = 0
        self.nesting = 0  # parentheses and prefix operators open around the current token

    # -- helpers
    @property
    def tok(self) -> _Tok:
        return self.toks[self.i]

    def error(self, message: str, tok: _Tok | None = None) -> STLSyntaxError:
        tok = tok or self.tok
        found = "end of input" if tok.kind == "end" else repr(_short(tok.value))
        return STLSyntaxError(self.text, tok.col, f"{message}, found {found}")

    def is_sym(self, value: str) -> bool:
        return self.tok.kind == "sym" and self.tok.value == value

    def is_op(self, letter: str) -> bool:
        return self.tok.kind == "word" and self.tok.value == letter

    def expect_sym(self, value: str, what: str | None = None) -> _Tok:
        if not self.is_sym(value):
            raise self.error(f"expected {what or repr(value)}")
        tok = self.tok
        self.i += 1
        return tok

    def integer(self) -> int:
        tok = self.tok
        if tok.kind != "num":
            raise self.error("expected an integer time bound")
        if not re.fullmatch(r"[+-]?[0-9]+", tok.value):
            raise STLSyntaxError(self.text, tok.col, f"time bound {_short(tok.value)} is not an integer")
        self.i += 1
        digits = tok.value.lstrip("+-").lstrip("0") or "0"  # int() refuses > 4300 digits
        negative = tok.value.startswith("-") and digits != "0"
        if negative:
            raise STLSyntaxError(self.text, tok.col, f"time bound {_short(tok.value)} is negative")
        if len(digits) > len(str(MAX_BOUND)) or int(digits) > MAX_BOUND:
            raise STLSyntaxError(
                self.text, tok.col, f"time bound {_short(tok.value)} is too large (at most {MAX_BOUND})"
            )
        return int(digits)

    def number(self, atom: str) -> float:
        tok = self.tok
        if tok.kind != "num":
            raise self.error(f"expected a number in {atom}(...)")
        value = float(tok.value)
        if not abs(value) <= MAX_NUMBER:
            raise STLSyntaxError(self.text, tok.col, f"number {_short(tok.value)} is too large "
                                 f"(at most {MAX_NUMBER:.4g} in magnitude, float32's largest)")
        self.i += 1
        return value

    def nest(self, tok: _Tok) -> None:
        """Enter one more level of parentheses or prefix operators (leave with ``unnest``)."""
        self.nesting += 1
        if self.nesting > MAX_NESTING:
            raise STLSyntaxError(
                self.text, tok.col, f"nesting deeper than {MAX_NESTING} (parentheses and prefix operators)"
            )

    def unnest(self) -> None:
        self.nesting -= 1

    def interval(self) -> tuple[int, int]:
        start = self.expect_sym("[", "'[' to open a time interval")
        a = self.integer()
        self.expect_sym(",", "',' between the interval bounds")
        b = self.integer()
        self.expect_sym("]", "']' to close the time interval")
        if a > b:
            raise STLSyntaxError(self.text, start.col, f"interval [{a},{b}] is empty (a > b)")
        return a, b

    # -- grammar
    def parse(self) -> Formula:
        node = self.or_expr()
        if self.tok.kind != "end":
            raise self.error("expected '&', '|', 'U[a,b]' or end of input")
        return node

    def or_expr(self) -> Formula:
        args = [self.and_expr()]
        while self.is_sym("|"):
            self.i += 1
            args.append(self.and_expr())
        return args[0] if len(args) == 1 else Or(tuple(args))

    def and_expr(self) -> Formula:
        args = [self.until_expr()]
        while self.is_sym("&"):
            self.i += 1
            args.append(self.until_expr())
        return args[0] if len(args) == 1 else And(tuple(args))

    def until_expr(self) -> Formula:
        left = self.prefix_expr()
        if not self.is_op("U"):
            return left
        self.i += 1
        a, b = self.interval()
        right = self.prefix_expr()
        if self.is_op("U"):
            raise self.error("'U' is not associative: add parentheses")
        return Until(a, b, left, right)

    def prefix_expr(self) -> Formula:
        tok = self.tok
        if self.is_sym("!"):
            self.nest(tok)
            self.i += 1
            node = Not(self.prefix_expr())
            self.unnest()
            return node
        for letter, cls in (("F", Eventually), ("G", Always)):
            if self.is_op(letter):
                self.nest(tok)
                self.i += 1
                a, b = self.interval()
                node = cls(a, b, self.prefix_expr())
                self.unnest()
                return node
        return self.primary()

    def primary(self) -> Formula:
        tok = self.tok
        if self.is_sym("("):
            self.nest(tok)
            self.i += 1
            node = self.or_expr()
            self.expect_sym(")", "')'")
            self.unnest()
            return node
        if tok.kind == "word" and tok.value == "true":
            self.i += 1
            return TrueF()
        if tok.kind == "word" and tok.value in ATOMS:
            return self.atom()
        raise self.error(f"expected a formula ('(', '!', 'F', 'G', 'true' or one of {sorted(ATOMS)})")

    def atom(self) -> Formula:
        tok = self.tok
        cls = ATOMS[tok.value]
        self.i += 1
        self.expect_sym("(", f"'(' after {tok.value}")
        values = []
        while True:
            values.append(self.number(tok.value))
            if self.is_sym(")"):
                self.i += 1
                break
            self.expect_sym(",", "',' or ')'")
        expected = cls.dim + 1
        if len(values) != expected:
            names = ", ".join(["x", "y", "z"][: cls.dim] + [cls.size_name])
            raise STLSyntaxError(
                self.text, tok.col, f"{tok.value} takes {expected} numbers ({names}), got {len(values)}"
            )
        try:
            return cls(*values)
        except ValueError as exc:
            raise STLSyntaxError(self.text, tok.col, str(exc)) from None


def parse(text: str) -> Formula:
    """Parse STL text into a :class:`Formula`; raises :class:`STLSyntaxError` (a ValueError)."""
    if not isinstance(text, str):
        raise TypeError(f"parse() takes a string, got {type(text).__name__}")
    return _Parser(text).parse()
