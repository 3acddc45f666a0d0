"""Property tests of the STL core: identities that must hold for every formula and trace."""

from __future__ import annotations

import math

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import formulas, formulas_with_true, trace

from ablate.stl import (
    Always,
    And,
    Eventually,
    Formula,
    Not,
    Or,
    Until,
    parse,
    robustness,
)
from ablate.stl.augment import augment

SETTINGS = settings(max_examples=150, deadline=None)
seeds = st.integers(0, 2**31 - 1)


def same(x: torch.Tensor, y: torch.Tensor, atol: float = 0.0) -> None:
    """Equal values, with equal infinities counting as equal."""
    np.testing.assert_allclose(x.numpy(), y.numpy(), rtol=0, atol=atol)


@SETTINGS
@given(formulas_with_true)
def test_parse_print_round_trip(f: Formula) -> None:
    assert parse(str(f)) == f


@SETTINGS
@given(st.lists(formulas, min_size=2, max_size=3), seeds)
def test_de_morgan(args, seed) -> None:
    pos = trace(seed)
    lhs = Not(And(tuple(args)))
    rhs = Or(tuple(Not(a) for a in args))
    same(robustness(lhs, pos), robustness(rhs, pos))
    same(robustness(lhs, pos, tau=7.0), robustness(rhs, pos, tau=7.0), atol=1e-9)


@SETTINGS
@given(formulas, st.integers(0, 14), st.integers(0, 14), seeds)
def test_eventually_is_not_always_not(f, a, width, seed) -> None:
    # Windows up to [14, 28] on a 12-step trace: many are clipped or entirely past the end.
    pos = trace(seed)
    same(robustness(Eventually(a, a + width, f), pos),
         robustness(Not(Always(a, a + width, Not(f))), pos))


@SETTINGS
@given(formulas, st.integers(1, 8), seeds)
def test_ood_augmentation_keeps_exact_robustness(f, k, seed) -> None:
    g = augment(And((f, Or((f, Not(f))))), k, np.random.default_rng(seed))
    pos = trace(seed)
    same(robustness(g, pos), robustness(And((f, Or((f, Not(f))))), pos))


def smooth_error_bound(f: Formula) -> float:
    """Sum over nodes of log(number of operands of each soft min/max): tau * |smooth - exact|
    is at most this, since every soft max of n values lies in [max, max + log(n) / tau] and
    every operator is 1-Lipschitz in the sup norm."""
    own = 0.0
    if isinstance(f, (And, Or)):
        own = math.log(len(f.args))
    elif isinstance(f, (Eventually, Always)):
        own = math.log(f.b - f.a + 1)
    elif isinstance(f, Until):
        w = f.b - f.a + 1
        own = math.log(f.a + 1) + 2 * math.log(w) + 2 * math.log(2)
    return own + sum(smooth_error_bound(c) for c in f.children)


@SETTINGS
@given(formulas, seeds)
def test_smooth_tends_to_exact(f, seed) -> None:
    pos = trace(seed)
    exact = robustness(f, pos)
    finite = torch.isfinite(exact)
    bound = smooth_error_bound(f)
    errors = []
    for tau in (10.0, 1e3, 1e5):
        smooth = robustness(f, pos, tau=tau)
        same(smooth[~finite], exact[~finite])  # empty windows: the same infinity
        err = (smooth[finite] - exact[finite]).abs().max().item() if finite.any() else 0.0
        assert err <= bound / tau + 1e-9
        errors.append(err)
    assert errors[-1] <= 1e-3 * (1 + bound)
