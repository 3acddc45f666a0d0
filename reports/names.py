"""One display name and one colour per method, the same in every figure.

A record's name is its method's as the paper writes it (Grad-lite, Grad, CEM, CTG, LTLDoG,
TeLoGraD, TeLoGraF, TeLoGraF Fast; a flow model on another encoder by its encoder: GRU,
Transformer, TreeLSTM, Goal), then its variants as a suffix in parentheses: the sampling steps
where they are not the method's own, the network where it is not the paper's U-Net (``MLP``),
and what tells its runs from others of the same method (the sweep a label was told apart by,
less ``study-``; a cell label's extra, ``e600``), and its declared deviations from the paper's
planner (``64 knots``, ``states only``, ``feasible plan``), and ``shuffled operands`` for an
evaluation on shuffled operands (the paper's validation). The colour is the method's, variants share it.
"""

from __future__ import annotations

import re

from reports.gather import SHUFFLED

CLASSICAL = {"grad_lite": "Grad-lite", "grad": "Grad", "cem": "CEM"}
GUIDED = {"ctg": "CTG", "ltldog": "LTLDoG"}
ENCODERS = {"gcn": "GCN", "gru": "GRU", "transformer": "Transformer", "treelstm": "TreeLSTM", "goal": "Goal",
            "lm": "LM"}
COLORS = {  # tab10 / tab20, one per method
    "Grad-lite": "#c5b0d5", "Grad": "#9467bd", "CEM": "#8c564b", "CTG": "#e377c2", "LTLDoG": "#bcbd22",
    "TeLoGraD": "#ff7f0e", "TeLoGraF": "#1f77b4", "TeLoGraF Fast": "#17becf", "GRU": "#2ca02c",
    "Transformer": "#d62728", "TreeLSTM": "#7f7f7f", "Goal": "#aec7e8", "LM": "#98df8a",
}
OTHER = "#555555"


def method_name(row: dict) -> str:
    """The method's own name, no variant: ``{"method": "flow-mlp", "encoder": "gcn", "ode_steps": 10}``
    -> ``"TeLoGraF Fast"``."""
    method = str(row.get("method") or "")
    base = method.split("-")[0]
    if method in CLASSICAL:
        return CLASSICAL[method]
    if base in GUIDED:
        return GUIDED[base]
    encoder = row.get("encoder") or ""
    if base == "ddpm":
        return "TeLoGraD" if encoder == "gcn" else f"{ENCODERS.get(encoder, encoder)} (DDPM)"
    if base == "flow" and encoder == "gcn":
        return "TeLoGraF Fast" if row.get("ode_steps") == 10 else "TeLoGraF"
    if base == "flow":
        return ENCODERS.get(encoder, encoder or method)
    return method or str(row.get("label") or "")


def _own_steps(row: dict, name: str) -> int | None:
    """The sampling steps a method is named at (None: any)."""
    if name == "TeLoGraF Fast":
        return 10
    if name in CLASSICAL.values():
        return None
    return 100 if name in ("TeLoGraF", "TeLoGraD", "CTG", "LTLDoG") else 10


def variants(row: dict, steps: bool = True) -> list[str]:
    """What sets a record apart from its method (see the module docstring)."""
    name, out = method_name(row), []
    if steps and row.get("ode_steps") is not None and row.get("ode_steps") != _own_steps(row, name):
        out.append(f"{row['ode_steps']} steps")
    method = str(row.get("method") or "")
    if "-" in method and method not in CLASSICAL:
        out.append(method.split("-", 1)[1].upper())
    label = str(row.get("label") or row.get("series") or "")
    sweep = re.search(r"\[([^\]]+)\]", label)
    if sweep:
        out.append(sweep.group(1).removeprefix("study-"))
    head = re.sub(r" \(\d+ steps\)| \+ refine \(\d+\)| \+ feasible plan|\s*\[[^\]]*\]", "",
                  label.replace(SHUFFLED, "")).strip()
    if "_" in head and head not in CLASSICAL:
        out.append(head.split("_", 1)[1])
    if row.get("refine_steps"):
        out.append(f"refined {row['refine_steps']}")
    out += [d for d in str(row.get("deviations") or "").split(", ") if d]  # knots, states only, feasible plan
    out += [SHUFFLED.removeprefix(" + ")] if row.get("operands") == "shuffled" else []
    return out


def display_name(row: dict, steps: bool = True) -> str:
    """``TeLoGraF Fast (MLP)``, ``GRU (MLP, augment)``, ``TeLoGraD (10 steps, MLP)``; ``steps=False``
    leaves the steps out (a figure whose x axis is the steps)."""
    extra = variants(row, steps)
    return method_name(row) + (f" ({', '.join(extra)})" if extra else "")


def color(row: dict) -> str:
    """The method's colour (:data:`COLORS`), the same for its variants."""
    name = method_name(row)
    return COLORS.get(name, COLORS.get(name.split(" (")[0], OTHER))
