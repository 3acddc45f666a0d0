"""Formula encodings for the encoders: graph (PyG), token sequence, and tree structure.

Node features (8), as in the reference: ``[type, t_start, t_end, x, y, z, r,
is_left_child_of_until]``, -1 where a field does not apply (z of a 2-D atom, the interval of a
non-temporal node, ...). ``r`` is the radius of a circle/sphere or the side of a box/cube.
Type ids follow the reference (0 and, 1 or, 2 not, 3 imply, 4 next, 5 eventually, 6 always,
7 until, 8 atom) and add 9 for box/cube atoms and 10 for ``true``, which the reference's
single atom type cannot tell apart.

Nodes are numbered bottom-up (post-order: every node after its children, the root last).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import singledispatch

import torch
from torch import Tensor

from ablate.stl.formula import (
    Always,
    And,
    Atom,
    Box,
    Cube,
    Eventually,
    Formula,
    Not,
    Or,
    TrueF,
    Until,
)

NODE_DIM = 8
TOKEN_DIM = 14
TOKENS = ("!", "&", "|", "F", "G", "U", "(", ")")  # one-hot slots 0..7 of a token

_TYPE = {And: 0, Or: 1, Not: 2, Eventually: 5, Always: 6, Until: 7, TrueF: 10}
ROUND_ATOM, SQUARE_ATOM = 8, 9


def node_type(node: Formula) -> int:
    if isinstance(node, Atom):
        return SQUARE_ATOM if isinstance(node, (Box, Cube)) else ROUND_ATOM
    return _TYPE[type(node)]


def _interval(node: Formula) -> tuple[float, float]:
    return (float(node.a), float(node.b)) if isinstance(node, (Eventually, Always, Until)) else (-1.0, -1.0)


def _geometry(node: Formula) -> tuple[float, float, float, float]:
    """(x, y, z, r) of an atom, -1 where absent."""
    if not isinstance(node, Atom):
        return (-1.0, -1.0, -1.0, -1.0)
    x, y, *z = node.center
    return (x, y, z[0] if z else -1.0, node.size)


def node_features(node: Formula, is_left_of_until: bool) -> list[float]:
    """The 8 features of one node."""
    return [float(node_type(node)), *_interval(node), *_geometry(node), float(is_left_of_until)]


@dataclass(frozen=True)
class TreeEncoding:
    """A formula as a tree numbered bottom-up.

    x: (N, 8) node features; children[i]: indices of node i's operands, in operand order
    (all < i); parent: (N,) long, -1 at the root (index N - 1); height: (N,) long, 0 at leaves,
    so nodes of equal height can be computed together."""

    x: Tensor
    children: tuple[tuple[int, ...], ...]
    parent: Tensor
    height: Tensor

    @property
    def num_nodes(self) -> int:
        return self.x.shape[0]


def tree(formula: Formula) -> TreeEncoding:
    """Number the nodes bottom-up and collect features, operands, parents and heights."""
    feats: list[list[float]] = []
    children: list[tuple[int, ...]] = []
    heights: list[int] = []

    def visit(node: Formula, is_left: bool) -> int:
        kids = tuple(
            visit(c, isinstance(node, Until) and k == 0) for k, c in enumerate(node.children)
        )
        feats.append(node_features(node, is_left))
        children.append(kids)
        heights.append(1 + max((heights[k] for k in kids), default=-1))
        return len(feats) - 1

    visit(formula, False)
    parent = [-1] * len(feats)
    for i, kids in enumerate(children):
        for k in kids:
            parent[k] = i
    return TreeEncoding(
        x=torch.tensor(feats, dtype=torch.float32),
        children=tuple(children),
        parent=torch.tensor(parent, dtype=torch.long),
        height=torch.tensor(heights, dtype=torch.long),
    )


def graph(formula: Formula):
    """PyG ``Data``: x (N, 8) float32, edge_index (2, N-1) long with edges child -> parent."""
    from torch_geometric.data import Data

    t = tree(formula)
    child = torch.nonzero(t.parent >= 0).squeeze(1)
    edge_index = torch.stack([child, t.parent[child]])
    return Data(x=t.x, edge_index=edge_index, num_nodes=t.num_nodes)


# ----------------------------------------------------------------------------- sequence


def _token(symbol: str | None, interval=(-1.0, -1.0), geometry=(-1.0, -1.0, -1.0, -1.0)) -> list[float]:
    onehot = [0.0] * len(TOKENS)
    if symbol is not None:
        onehot[TOKENS.index(symbol)] = 1.0
    return [*onehot, *interval, *geometry]


@singledispatch
def _tokens(node: Formula) -> list[list[float]]:
    raise TypeError(f"no token encoding for {type(node).__name__}")


def _operand(node: Formula, min_level: int) -> list[list[float]]:
    inner = _tokens(node)
    return [_token("("), *inner, _token(")")] if node.level < min_level else inner


@_tokens.register(TrueF)
@_tokens.register(Atom)
def _(node: Formula) -> list[list[float]]:
    return [_token(None, geometry=_geometry(node))]


@_tokens.register
def _(node: Not) -> list[list[float]]:
    return [_token(node.symbol), *_operand(node.child, node.child_min_level)]


@_tokens.register(Eventually)
@_tokens.register(Always)
def _(node: Formula) -> list[list[float]]:
    return [_token(node.symbol, _interval(node)), *_operand(node.child, node.child_min_level)]


@_tokens.register(And)
@_tokens.register(Or)
def _(node: Formula) -> list[list[float]]:
    out: list[list[float]] = []
    for k, child in enumerate(node.args):
        if k:
            out.append(_token(node.symbol))
        out += _operand(child, node.child_min_level)
    return out


@_tokens.register
def _(node: Until) -> list[list[float]]:
    return [
        *_operand(node.left, node.child_min_level),
        _token(node.symbol, _interval(node)),
        *_operand(node.right, node.child_min_level),
    ]


def sequence(formula: Formula) -> Tensor:
    """Infix tokens in the order of ``str(formula)``: (L, 14) float32.

    Per token: one-hot over ``! & | F G U ( )`` (8), (t_start, t_end) on F/G/U tokens, then
    (x, y, z, r) on atom tokens; -1 where a field does not apply. An atom token has no one-hot
    bit; ``true`` is a token with every field off. The 14-d layout (the reference's) does not
    tell a circle from a box of the same numbers: templates use one shape per role."""
    return torch.tensor(_tokens(formula), dtype=torch.float32)
