"""The paper's numbers, as data, and how our methods map onto its columns.

Source: TeLoGraF (ICML 2025), Fig. 2 (val satisfaction / seconds per STL on a GPU) and the
Dubins ODE-step ablation, as transcribed in ``../shared/REFERENCE.md`` ("Headline numbers").
"""

from __future__ import annotations

METHODS = ["Grad-lite", "Grad", "CEM", "CTG", "LTLDoG", "TeLoGraD", "TeLoGraF", "Fast"]
ENVS = {"linear": "Linear", "dubins": "Dubins", "pointmaze": "PointMaze", "antmaze": "AntMaze",
        "panda": "Panda"}  # our env name -> the paper's

_ROWS = {  # env: one (val satisfaction, seconds per STL) per METHODS entry; None: not in the paper
    "Linear": [(.34, 1.0), (.95, 4.9), (.33, 3.4), (.37, 4.2), (.37, 1.4), (.52, 1.25), (.49, 1.4), (.51, 0.15)],
    "Dubins": [(.16, 1.4), (.60, 6.8), (.49, 4.2), (.30, 5.9), (.30, 2.1), (.63, 1.3), (.46, 1.25), (.46, 0.2)],
    "PointMaze": [None, None, None, None, (.91, 19), (.99, 13.7), (.94, 18.6), (.98, 1.5)],
    "AntMaze": [None, None, None, None, (.96, 32), (.99, 19.6), (.98, 19.3), (.93, 1.6)],
    "Panda": [(.07, 5.6), (.30, 17), (.23, 8.3), (.45, 5.0), (.45, 1.6), (.83, 1.35), (.59, 1.3), (.42, 0.1)],
}
# (paper env, paper method) -> (val satisfaction, seconds per STL)
HEADLINE = {(env, m): cell for env, cells in _ROWS.items() for m, cell in zip(METHODS, cells) if cell}

# Dubins, TeLoGraF: ODE steps -> (train, val) satisfaction
ODE_STEPS = {"env": "dubins", "method": "TeLoGraF", "points": {100: (0.97, 0.45), 2: (0.94, 0.34)}}

_CLASSICAL = {"grad_lite": "Grad-lite", "grad": "Grad", "cem": "CEM"}


def paper_method(row: dict) -> str | None:
    """The paper's column for a tidy-table row (method, encoder, ode_steps, refine_steps, ood),
    or ``None`` when the paper has no such method (refined plans, OOD specs, other encoders)."""
    if row.get("ood") or row.get("refine_steps"):
        return None
    method, encoder, steps = row.get("method"), row.get("encoder"), row.get("ode_steps")
    if method in _CLASSICAL:
        return _CLASSICAL[method]
    if method == "ctg":
        return "CTG"
    if method == "ltldog":
        return "LTLDoG"
    if method == "ddpm" and encoder == "gcn":
        return "TeLoGraD"
    if method == "flow" and encoder == "gcn":
        return {100: "TeLoGraF", 10: "Fast"}.get(steps)
    return None


def paper_variant(row: dict) -> str | None:
    """The paper's column a run on another network fills as a variant (``flow-mlp`` with gcn at
    10 steps -> ``"Fast"``), or ``None``: where :func:`paper_method` is not ``None``, or the
    method has no ``-<net>`` suffix."""
    method = str(row.get("method") or "")
    if paper_method(row) or "-" not in method:
        return None
    return paper_method({**row, "method": method.split("-")[0]})


def paper_cell(env: str, method: str | None) -> tuple[float, float] | None:
    """The paper's (val satisfaction, seconds per STL) for our env name and a paper method."""
    return HEADLINE.get((ENVS.get(str(env).lower(), ""), method))
