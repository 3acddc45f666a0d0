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
# the sampling the paper's learned baselines are evaluated with (REFERENCE.md, "Models" and
# "Baselines"): DDPM at 100 steps; CTG and LTLDoG sample 100 steps, guiding the last 10
PAPER_STEPS = {"ddpm": 100, "ctg": 100, "ltldog": 100}
_GUIDED = {"ctg": "CTG", "ltldog": "LTLDoG"}


def paper_method(row: dict) -> str | None:
    """The paper's column for a tidy-table row (method, encoder, ode_steps, refine_steps, ood),
    or ``None`` when the paper has no such method (refined plans, OOD specs, other encoders) or
    the run is not evaluated as the paper evaluates it (:func:`paper_mismatch`). Flow matching
    with GCN at 100 ODE steps is TeLoGraF, at 10 TeLoGraF (Fast); DDPM with GCN at 100 steps
    TeLoGraD; CTG and LTLDoG at 100 steps (guiding the last 10). A run with declared
    deviations from the paper's planner (``deviations``: knots, states only, the feasible
    plan) fills its column only as a variant (:func:`paper_variant`)."""
    if row.get("ood") or row.get("refine_steps") or row.get("deviations"):
        return None
    method, encoder, steps = row.get("method"), row.get("encoder"), row.get("ode_steps")
    if method in _CLASSICAL:
        return _CLASSICAL[method]
    if method in PAPER_STEPS and steps != PAPER_STEPS[method]:
        return None
    if method in _GUIDED:
        return _GUIDED[method]
    if method == "ddpm" and encoder == "gcn":
        return "TeLoGraD"
    if method == "flow" and encoder == "gcn":
        return {100: "TeLoGraF", 10: "Fast"}.get(steps)
    return None


def paper_mismatch(row: dict) -> str | None:
    """Why a run of a paper method does not fill its column (``None`` where it does, or where
    the paper has no such method): a DDPM, CTG or LTLDoG run sampled with other steps than the
    paper's, e.g. ``"CTG sampled 10 steps; the paper's 100, guiding the last 10"``."""
    if row.get("ood") or row.get("refine_steps"):
        return None
    method, steps = str(row.get("method") or "").split("-")[0], row.get("ode_steps")
    if method not in PAPER_STEPS or steps == PAPER_STEPS[method] or (method == "ddpm" and row.get("encoder") != "gcn"):
        return None
    name = _GUIDED.get(method, "TeLoGraD")
    return (f"{name} sampled {steps} steps; the paper's {PAPER_STEPS[method]}"
            + (", guiding the last 10" if method in _GUIDED else ""))


def paper_column(row: dict) -> str | None:
    """The paper's column a run would fill if it were evaluated as the paper does (for
    :func:`paper_mismatch` runs): ``CTG``, ``LTLDoG`` or ``TeLoGraD``."""
    method = str(row.get("method") or "").split("-")[0]
    return _GUIDED.get(method, "TeLoGraD") if method in PAPER_STEPS else None


def paper_variant(row: dict) -> str | None:
    """The paper's column a run on another network or with declared deviations fills as a
    variant (``flow-mlp`` with gcn at 10 steps -> ``"Fast"``; ``flow`` with ``64 knots``
    the same), or ``None``: where :func:`paper_method` is not ``None``, or the run has neither."""
    method = str(row.get("method") or "")
    if paper_method(row) or ("-" not in method and not row.get("deviations")):
        return None
    return paper_method({**row, "method": method.split("-")[0], "deviations": ""})


def paper_cell(env: str, method: str | None) -> tuple[float, float] | None:
    """The paper's (val satisfaction, seconds per STL) for our env name and a paper method."""
    return HEADLINE.get((ENVS.get(str(env).lower(), ""), method))
