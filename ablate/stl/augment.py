"""Out-of-distribution augmentation (paper sec. 5.5): duplicate operands of ``&`` and ``|``.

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
