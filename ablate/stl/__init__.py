"""Signal Temporal Logic: syntax tree, text syntax, batched robustness, templates, encodings."""

from ablate.stl.formula import (
    ATOMS,
    Always,
    And,
    Atom,
    Box,
    Circle,
    Cube,
    Eventually,
    Formula,
    Not,
    Or,
    Sphere,
    TrueF,
    Until,
)
from ablate.stl.parser import STLSyntaxError, parse
from ablate.stl.robustness import batch_robustness, finite_or_lowest, robustness, signal

__all__ = [
    "ATOMS", "Always", "And", "Atom", "Box", "Circle", "Cube", "Eventually", "Formula", "Not",
    "Or", "Sphere", "TrueF", "Until", "STLSyntaxError", "parse", "batch_robustness",
    "finite_or_lowest", "robustness", "signal",
]
