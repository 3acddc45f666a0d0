"""Formula variants that keep the meaning. OOD augmentation (paper sec. 5.5) duplicates operands
of ``&`` and ``|``; :func:`shuffle_operands` permutes them.

``A & B`` may become ``A & B & B``: min and max ignore repeated operands, so the exact
robustness of every trajectory is unchanged while the syntax tree grows.
"""

from __future__ import annotations

import numpy as np

from ablate.stl.formula import And, Formula, Or


def augment(formula: Formula, k: int, rng: np.random.Generator) -> Formula:
    """Give every ``&``/``|`` node 1..k extra copies of randomly chosen operands.

    Operands are augmented first (bottom-up), so a copy carries its own copies. ``k = 0``
    returns ``formula`` unchanged."""
    if k < 0:
        raise ValueError(f"augment: k must be >= 0, got {k}")
    if k == 0:
        return formula
    children = tuple(augment(c, k, rng) for c in formula.children)
    if isinstance(formula, (And, Or)):
        extra = int(rng.integers(1, k + 1))
        children += tuple(children[i] for i in rng.integers(0, len(children), size=extra))
    return formula.with_children(children) if children else formula


def shuffle_operands(formula: Formula, rng: np.random.Generator) -> Formula:
    """Permute the operands of every ``&``/``|`` node at random, recursively (the reference
    code's validation-time ``rand_aug``). Min and max do not depend on the order, so the
    exact and the smooth robustness of every trajectory are unchanged; only the order an
    encoder reads (a sequence's tokens, a graph's node numbering) changes."""
    children = tuple(shuffle_operands(c, rng) for c in formula.children)
    if isinstance(formula, (And, Or)):
        children = tuple(children[i] for i in rng.permutation(len(children)))
    return formula.with_children(children) if children else formula
