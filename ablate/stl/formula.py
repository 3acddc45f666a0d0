"""Immutable STL formula syntax tree and its text form.

Every node is a frozen dataclass, so formulas are hashable, compare by value and can be shared
freely (a "deep copy" of a subformula is the subformula itself). ``str(f)`` prints the text
syntax that :func:`ablate.stl.parse` reads back: ``parse(str(f)) == f``.

Precedence, loose to tight: ``|``, ``&``, ``U[a,b]`` (binary, non-associative), the prefix
operators ``!``, ``F[a,b]``, ``G[a,b]``, then atoms and parentheses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Iterator

#: largest time bound (steps) a temporal operator takes; exact in float64, finite in float32
MAX_BOUND = 10**15
#: largest coordinate or size (in magnitude) an atom takes: float32's largest value, so that
#: float32 traces and the float32 encodings of every formula stay finite
MAX_NUMBER = 3.4028234663852886e38

# Print levels: a child whose level is <= the slot's minimum gets parentheses.
_OR, _AND, _UNTIL, _PREFIX, _ATOM = range(5)


def _num(value: float) -> str:
    """Shortest text that reads back as exactly ``value`` (``1.0`` prints as ``1``)."""
    if value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(value)


def _wrap(child: Formula, min_level: int) -> str:
    text = str(child)
    return f"({text})" if child.level < min_level else text


def _check_interval(a: int, b: int) -> None:
    for name, v in (("a", a), ("b", b)):
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValueError(f"interval bound {name}={v!r} must be an integer number of steps")
    if a < 0:
        raise ValueError(f"interval [{a},{b}] has a negative bound")
    if a > b:
        raise ValueError(f"interval [{a},{b}] is empty: a > b")
    if b > MAX_BOUND:
        raise ValueError(f"interval [{a},{b}]: bounds must be at most {MAX_BOUND} steps")


def _check_size(kind: str, name: str, value: float) -> None:
    if not 0 < value <= MAX_NUMBER:  # NaN fails too
        raise ValueError(f"{kind}: {name} must be positive and finite (at most {MAX_NUMBER:.4g}, "
                         f"float32's largest), got {value!r}")


def _check_coords(kind: str, coords: tuple[float, ...]) -> None:
    if not all(abs(c) <= MAX_NUMBER for c in coords):  # NaN fails too
        raise ValueError(f"{kind}: coordinates must be finite (within +-{MAX_NUMBER:.4g}, "
                         f"float32's largest), got {coords!r}")


class Formula:
    """Base class of every STL node. Subclasses are frozen dataclasses."""

    level: ClassVar[int]
    #: operands whose level is below this are printed in parentheses
    child_min_level: ClassVar[int] = _PREFIX

    @property
    def children(self) -> tuple[Formula, ...]:
        return ()

    def with_children(self, children: tuple[Formula, ...]) -> Formula:
        """The same node over new operands (same interval, same parameters)."""
        return self

    def walk(self) -> Iterator[Formula]:
        """Every node of the tree, parents before children (pre-order)."""
        yield self
        for child in self.children:
            yield from child.walk()

    @property
    def num_nodes(self) -> int:
        return sum(1 for _ in self.walk())

    @property
    def depth(self) -> int:
        return 1 + max((c.depth for c in self.children), default=0)

    @property
    def horizon(self) -> int:
        """Trace length needed so that no window of this formula is clipped at t = 0."""
        return 1 + max((c.horizon for c in self.children), default=0)

    def robustness(self, pos, tau: float | None = None):
        """Robustness at t = 0: ``pos`` (B, L, d) -> (B,). Exact if ``tau`` is None, else
        smooth (log-sum-exp with temperature ``tau``). See :mod:`ablate.stl.robustness`."""
        from ablate.stl.robustness import robustness

        return robustness(self, pos, tau=tau)


# ----------------------------------------------------------------------------- atoms


@dataclass(frozen=True)
class TrueF(Formula):
    """The constant ``true``; robustness +inf."""

    level: ClassVar[int] = _ATOM

    def __str__(self) -> str:
        return "true"


@dataclass(frozen=True)
class Atom(Formula):
    """A region predicate, positive inside. Subclasses fix the shape and dimension."""

    level: ClassVar[int] = _ATOM
    kind: ClassVar[str]
    dim: ClassVar[int]
    size_name: ClassVar[str]

    @property
    def center(self) -> tuple[float, ...]:
        raise NotImplementedError

    @property
    def size(self) -> float:
        return getattr(self, self.size_name)

    @property
    def bounding_radius(self) -> float:
        """Radius of the smallest ball around the center that contains the region."""
        raise NotImplementedError

    def __post_init__(self) -> None:
        for name in ("x", "y", "z", self.size_name):
            if hasattr(self, name):
                object.__setattr__(self, name, float(getattr(self, name)))
        _check_coords(self.kind, self.center)
        _check_size(self.kind, self.size_name, self.size)

    def __str__(self) -> str:
        return f"{self.kind}({', '.join(_num(v) for v in (*self.center, self.size))})"


@dataclass(frozen=True)
class Circle(Atom):
    """Disc ``||p - (x, y)||_2 <= r``; margin ``r - ||p - c||_2``."""

    x: float
    y: float
    r: float
    kind: ClassVar[str] = "circle"
    dim: ClassVar[int] = 2
    size_name: ClassVar[str] = "r"

    @property
    def center(self) -> tuple[float, ...]:
        return (self.x, self.y)

    @property
    def bounding_radius(self) -> float:
        return self.r


@dataclass(frozen=True)
class Box(Atom):
    """Axis-aligned square of side ``side``; margin ``side/2 - ||p - c||_inf``."""

    x: float
    y: float
    side: float
    kind: ClassVar[str] = "box"
    dim: ClassVar[int] = 2
    size_name: ClassVar[str] = "side"

    @property
    def center(self) -> tuple[float, ...]:
        return (self.x, self.y)

    @property
    def bounding_radius(self) -> float:
        return self.side / 2 * math.sqrt(2)


@dataclass(frozen=True)
class Sphere(Atom):
    """Ball ``||p - (x, y, z)||_2 <= r``."""

    x: float
    y: float
    z: float
    r: float
    kind: ClassVar[str] = "sphere"
    dim: ClassVar[int] = 3
    size_name: ClassVar[str] = "r"

    @property
    def center(self) -> tuple[float, ...]:
        return (self.x, self.y, self.z)

    @property
    def bounding_radius(self) -> float:
        return self.r


@dataclass(frozen=True)
class Cube(Atom):
    """Axis-aligned cube of side ``side``."""

    x: float
    y: float
    z: float
    side: float
    kind: ClassVar[str] = "cube"
    dim: ClassVar[int] = 3
    size_name: ClassVar[str] = "side"

    @property
    def center(self) -> tuple[float, ...]:
        return (self.x, self.y, self.z)

    @property
    def bounding_radius(self) -> float:
        return self.side / 2 * math.sqrt(3)


ATOMS: dict[str, type[Atom]] = {cls.kind: cls for cls in (Circle, Box, Sphere, Cube)}

# ----------------------------------------------------------------------------- operators


@dataclass(frozen=True)
class Not(Formula):
    child: Formula
    level: ClassVar[int] = _PREFIX
    symbol: ClassVar[str] = "!"

    @property
    def children(self) -> tuple[Formula, ...]:
        return (self.child,)

    def with_children(self, children: tuple[Formula, ...]) -> Formula:
        (child,) = children
        return Not(child)

    @property
    def horizon(self) -> int:
        return self.child.horizon

    def __str__(self) -> str:
        return "!" + _wrap(self.child, self.child_min_level)


@dataclass(frozen=True)
class _NAry(Formula):
    args: tuple[Formula, ...]
    symbol: ClassVar[str]

    def __post_init__(self) -> None:
        object.__setattr__(self, "args", tuple(self.args))
        if len(self.args) < 2:
            raise ValueError(f"'{self.symbol}' needs at least 2 operands, got {len(self.args)}")

    @property
    def children(self) -> tuple[Formula, ...]:
        return self.args

    def with_children(self, children: tuple[Formula, ...]) -> Formula:
        return type(self)(tuple(children))

    @property
    def horizon(self) -> int:
        return max(c.horizon for c in self.args)

    def __str__(self) -> str:
        return f" {self.symbol} ".join(_wrap(c, self.child_min_level) for c in self.args)


# A nested node of the same n-ary operator keeps its parentheses, so parsing restores it.
@dataclass(frozen=True)
class And(_NAry):
    level: ClassVar[int] = _AND
    child_min_level: ClassVar[int] = _AND + 1
    symbol: ClassVar[str] = "&"


@dataclass(frozen=True)
class Or(_NAry):
    level: ClassVar[int] = _OR
    child_min_level: ClassVar[int] = _OR + 1
    symbol: ClassVar[str] = "|"


@dataclass(frozen=True)
class _Temporal(Formula):
    a: int
    b: int
    child: Formula
    symbol: ClassVar[str]
    level: ClassVar[int] = _PREFIX

    def __post_init__(self) -> None:
        _check_interval(self.a, self.b)

    @property
    def children(self) -> tuple[Formula, ...]:
        return (self.child,)

    def with_children(self, children: tuple[Formula, ...]) -> Formula:
        (child,) = children
        return type(self)(self.a, self.b, child)

    @property
    def horizon(self) -> int:
        return self.b + self.child.horizon

    def __str__(self) -> str:
        return f"{self.symbol}[{self.a},{self.b}] " + _wrap(self.child, self.child_min_level)


@dataclass(frozen=True)
class Eventually(_Temporal):
    """``F[a,b] child``: max of ``child`` over [t+a, t+b]."""

    symbol: ClassVar[str] = "F"


@dataclass(frozen=True)
class Always(_Temporal):
    """``G[a,b] child``: min of ``child`` over [t+a, t+b]."""

    symbol: ClassVar[str] = "G"


@dataclass(frozen=True)
class Until(Formula):
    """``left U[a,b] right``: sup over t' in [t+a, t+b] of min(right(t'), inf over
    [t, t'] of left), the paper's eq. 2 (the left side must also hold at t')."""

    a: int
    b: int
    left: Formula
    right: Formula
    level: ClassVar[int] = _UNTIL
    symbol: ClassVar[str] = "U"

    def __post_init__(self) -> None:
        _check_interval(self.a, self.b)

    @property
    def children(self) -> tuple[Formula, ...]:
        return (self.left, self.right)

    def with_children(self, children: tuple[Formula, ...]) -> Formula:
        left, right = children
        return Until(self.a, self.b, left, right)

    @property
    def horizon(self) -> int:
        return self.b + max(self.left.horizon, self.right.horizon)

    def __str__(self) -> str:
        return (
            f"{_wrap(self.left, self.child_min_level)} {self.symbol}[{self.a},{self.b}] "
            f"{_wrap(self.right, self.child_min_level)}"
        )
