"""Recursive-descent parser for the STL text syntax (see :mod:`ablate.stl.formula`).

Grammar, loose to tight::

    or     := and ('|' and)*
    and    := until ('&' until)*
    until  := prefix ('U' interval prefix)?        # non-associative
    prefix := '!' prefix | ('F' | 'G') interval prefix | primary
    primary:= '(' or ')' | 'true' | ATOM '(' number (',' number)* ')'
    interval := '[' int ',' int ']'
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ablate.stl.formula import (
    ATOMS,
    Always,
    And,
    Eventually,
    Formula,
    Not,
    Or,
    TrueF,
    Until,
)

_TOKEN = re.compile(
    r"\s*(?:(?P<num>[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)|(?P<word>[A-Za-z_]\w*)"
    r"|(?P<sym>[()\[\],!&|]))"
)


class STLSyntaxError(ValueError):
    """Malformed STL text; the message shows the column and a caret under it."""

    def __init__(self, text: str, column: int, message: str) -> None:
        self.text, self.column, self.reason = text, column, message
        caret = " " * column + "^"
        super().__init__(f"{message} at column {column + 1}:\n  {text}\n  {caret}")


@dataclass(frozen=True)
class _Tok:
    kind: str  # 'num', 'word', 'sym' or 'end'
    value: str
    col: int


def _tokenize(text: str) -> list[_Tok]:
    tokens, i = [], 0
    while i < len(text):
        if text[i:].strip() == "":
            break
        m = _TOKEN.match(text, i)
        if m is None or m.end() == i:
            col = i + len(text[i:]) - len(text[i:].lstrip())
            raise STLSyntaxError(text, col, f"unexpected character {text[col]!r}")
        kind = m.lastgroup
        tokens.append(_Tok(kind, m.group(kind), m.start(kind)))
        i = m.end()
    tokens.append(_Tok("end", "", len(text)))
    return tokens


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.toks = _tokenize(text)
        self.i = 0

    # -- helpers
    @property
    def tok(self) -> _Tok:
        return self.toks[self.i]

    def error(self, message: str, tok: _Tok | None = None) -> STLSyntaxError:
        tok = tok or self.tok
        found = "end of input" if tok.kind == "end" else repr(tok.value)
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
        if not re.fullmatch(r"[+-]?\d+", tok.value):
            raise STLSyntaxError(self.text, tok.col, f"time bound {tok.value} is not an integer")
        self.i += 1
        value = int(tok.value)
        if value < 0:
            raise STLSyntaxError(self.text, tok.col, f"time bound {value} is negative")
        return value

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
        if self.is_sym("!"):
            self.i += 1
            return Not(self.prefix_expr())
        for letter, cls in (("F", Eventually), ("G", Always)):
            if self.is_op(letter):
                self.i += 1
                a, b = self.interval()
                return cls(a, b, self.prefix_expr())
        return self.primary()

    def primary(self) -> Formula:
        tok = self.tok
        if self.is_sym("("):
            self.i += 1
            node = self.or_expr()
            self.expect_sym(")", "')'")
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
            if self.tok.kind != "num":
                raise self.error(f"expected a number in {tok.value}(...)")
            values.append(float(self.tok.value))
            self.i += 1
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
