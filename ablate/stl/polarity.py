"""Which atoms of a formula are goals and which are obstacles."""

from __future__ import annotations

from ablate.stl.formula import Atom, Formula, Not


def atom_polarity(formula: Formula) -> dict[Atom, bool]:
    """Each atom -> True if it only ever appears under an odd number of negations (an
    obstacle), False if it appears positively somewhere (a goal)."""
    seen: dict[Atom, bool] = {}

    def visit(node: Formula, negated: bool) -> None:
        if isinstance(node, Atom):
            seen[node] = seen.get(node, True) and negated
        for child in node.children:
            visit(child, negated != isinstance(node, Not))

    visit(formula, False)
    return seen


