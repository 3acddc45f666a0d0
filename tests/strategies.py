"""Hypothesis strategies shared by the property tests: random formulas and traces."""

from __future__ import annotations

import torch
from hypothesis import strategies as st

from ablate.stl import Always, And, Box, Circle, Eventually, Not, Or, TrueF, Until

coord = st.integers(-20, 20).map(lambda v: v / 10)
size = st.integers(1, 20).map(lambda v: v / 10)
atoms = st.one_of(
    st.builds(Circle, coord, coord, size),
    st.builds(Box, coord, coord, size),
)


@st.composite
def intervals(draw, max_b: int = 8):
    a = draw(st.integers(0, max_b))
    return a, draw(st.integers(a, max_b))


def _extend(children):
    temporal = st.tuples(intervals(), children)
    return st.one_of(
        st.builds(Not, children),
        st.lists(children, min_size=2, max_size=3).map(lambda c: And(tuple(c))),
        st.lists(children, min_size=2, max_size=3).map(lambda c: Or(tuple(c))),
        temporal.map(lambda t: Eventually(t[0][0], t[0][1], t[1])),
        temporal.map(lambda t: Always(t[0][0], t[0][1], t[1])),
        st.tuples(intervals(), children, children).map(lambda t: Until(*t[0], t[1], t[2])),
    )


formulas = st.recursive(atoms, _extend, max_leaves=6)
formulas_with_true = st.recursive(st.one_of(atoms, st.just(TrueF())), _extend, max_leaves=6)


def trace(seed: int, batch: int = 16, length: int = 12, dtype=torch.float64) -> torch.Tensor:
    """Random 2-D trajectories (batch, length, 2) in [-2.5, 2.5]^2, fixed by ``seed``."""
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(batch, length, 2, generator=g, dtype=dtype) * 5 - 2.5)
