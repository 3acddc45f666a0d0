"""Graph, tree and token encodings: the documented layout, and what permutations preserve."""

from __future__ import annotations

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import formulas

from ablate.stl import And, Formula, Or, Until, parse
from ablate.stl.encode import NODE_DIM, TOKEN_DIM, TOKENS, graph, sequence, tree

EXAMPLE = "F[0,20] circle(1, 2, 0.5) & G[0,63] !box(0, 0, 1) & (!circle(3, 3, 1)) U[0,63] sphere(-2, 1, 3, 0.6)"


def test_graph_features_follow_the_layout() -> None:
    data = graph(parse(EXAMPLE))
    # bottom-up numbering; [type, t_start, t_end, x, y, z, r, is_left_child_of_until]
    expected = [
        [8, -1, -1, 1, 2, -1, 0.5, 0],  # circle(1, 2, 0.5)
        [5, 0, 20, -1, -1, -1, -1, 0],  # F[0,20]
        [9, -1, -1, 0, 0, -1, 1, 0],  # box(0, 0, 1): side in the r slot
        [2, -1, -1, -1, -1, -1, -1, 0],  # !
        [6, 0, 63, -1, -1, -1, -1, 0],  # G[0,63]
        [8, -1, -1, 3, 3, -1, 1, 0],  # circle(3, 3, 1)
        [2, -1, -1, -1, -1, -1, -1, 1],  # ! : left operand of U
        [8, -1, -1, -2, 1, 3, 0.6, 0],  # sphere(-2, 1, 3, 0.6)
        [7, 0, 63, -1, -1, -1, -1, 0],  # U[0,63]
        [0, -1, -1, -1, -1, -1, -1, 0],  # & (root)
    ]
    assert data.x.shape == (10, NODE_DIM) and data.x.dtype == torch.float32
    torch.testing.assert_close(data.x, torch.tensor(expected, dtype=torch.float32))
    # edges child -> parent
    assert data.edge_index.tolist() == [[0, 1, 2, 3, 4, 5, 6, 7, 8], [1, 9, 3, 4, 9, 6, 8, 8, 9]]


def canonical(x: torch.Tensor, edge_index: torch.Tensor) -> str:
    """A canonical form of a rooted tree given as a graph with child -> parent edges: equal
    for two graphs exactly when they are isomorphic as labelled rooted trees."""
    kids: dict[int, list[int]] = {i: [] for i in range(x.shape[0])}
    for c, p in edge_index.t().tolist():
        kids[p].append(c)
    roots = set(kids) - {c for c, _ in edge_index.t().tolist()}
    assert len(roots) == 1

    def form(i: int) -> str:
        return f"{x[i].tolist()}(" + ",".join(sorted(form(k) for k in kids[i])) + ")"

    return form(roots.pop())


def permute_operands(f: Formula, rng: np.random.Generator) -> Formula:
    children = tuple(permute_operands(c, rng) for c in f.children)
    if isinstance(f, (And, Or)):
        children = tuple(children[i] for i in rng.permutation(len(children)))
    return f.with_children(children) if children else f


@settings(max_examples=100, deadline=None)
@given(formulas, st.integers(0, 10**6))
def test_permuting_and_or_operands_gives_an_isomorphic_graph(f: Formula, seed: int) -> None:
    g = permute_operands(f, np.random.default_rng(seed))
    a, b = graph(f), graph(g)
    assert canonical(a.x, a.edge_index) == canonical(b.x, b.edge_index)


def test_swapping_until_operands_is_not_isomorphic() -> None:
    f = parse("circle(0, 0, 1) U[0,5] circle(2, 2, 1)")
    g = Until(f.a, f.b, f.right, f.left)
    a, b = graph(f), graph(g)
    assert canonical(a.x, a.edge_index) != canonical(b.x, b.edge_index)


@settings(max_examples=100, deadline=None)
@given(formulas)
def test_tree_is_bottom_up_and_matches_the_graph(f: Formula) -> None:
    t, data = tree(f), graph(f)
    assert t.num_nodes == f.num_nodes == data.num_nodes
    assert t.parent[-1] == -1 and (t.parent[:-1] > torch.arange(t.num_nodes - 1)).all()
    for i, kids in enumerate(t.children):
        assert all(k < i and t.parent[k] == i for k in kids)
        assert t.height[i] == (1 + max(t.height[k] for k in kids) if kids else 0)
    torch.testing.assert_close(t.x, data.x)
    edges = {(c, p) for c, p in data.edge_index.t().tolist()}
    assert edges == {(k, i) for i, kids in enumerate(t.children) for k in kids}


def test_sequence_follows_the_text() -> None:
    f = parse("(circle(1, 2, 0.5) & box(0, 0, 1)) & F[2,5] !circle(3, 3, 1)")
    seq = sequence(f)
    assert seq.shape == (9, TOKEN_DIM) and seq.dtype == torch.float32
    onehot = seq[:, : len(TOKENS)]
    read = [TOKENS[int(r.argmax())] if r.any() else "atom" for r in onehot]
    assert read == ["(", "atom", "&", "atom", ")", "&", "F", "!", "atom"]
    assert (onehot.sum(1) <= 1).all()
    # time fields on F only, geometry on atoms only; -1 elsewhere
    assert seq[6, 8:10].tolist() == [2, 5]
    assert seq[[0, 1, 2, 3, 4, 5, 7, 8], 8:10].eq(-1).all()
    assert seq[1, 10:].tolist() == [1, 2, -1, 0.5]
    assert seq[3, 10:].tolist() == [0, 0, -1, 1]
    assert seq[8, 10:].tolist() == [3, 3, -1, 1]
    assert seq[[0, 2, 4, 5, 6, 7], 10:].eq(-1).all()


@settings(max_examples=100, deadline=None)
@given(formulas)
def test_sequence_has_one_token_per_symbol_of_the_text(f: Formula) -> None:
    text = str(f)
    atoms = sum(1 for n in f.walk() if not n.children)
    # operators and parentheses each appear once in the text as a character
    ops = sum(text.count(c) for c in "!&|()") - 2 * atoms  # atoms contain one '(' and ')'
    temporal = sum(text.count(c) for c in "FGU")
    assert sequence(f).shape == (atoms + ops + temporal, TOKEN_DIM)


def test_encodings_of_true() -> None:
    f = parse("true | F[0,3] true")
    assert graph(f).x[:, 0].tolist() == [10, 10, 5, 1]
    assert sequence(f)[0].tolist() == [0] * 8 + [-1] * 6
