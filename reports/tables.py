"""Markdown tables of the figures' records (see :mod:`reports.views`), ours beside the paper's."""

from __future__ import annotations

from reports.paper import ENVS, HEADLINE, METHODS
from reports.views import TEMPLATES


def fmt(x, spec: str = ".3f") -> str:
    return "–" if x is None else format(x, spec)


def paper_text(cell: tuple[float, float] | None) -> str:
    """``(0.95, 4.9)`` -> ``"0.95 / 4.9 s"``."""
    return "–" if cell is None else f"{cell[0]:.2f} / {cell[1]:g} s"


def markdown(headers: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def main_table(records: list[dict]) -> str:
    """env x label: val / train satisfaction, median seconds per spec, the paper's cell."""
    return markdown(
        ["env", "method", "paper name", "val satisfaction", "train satisfaction", "val sat. (predicted states)",
         "median s/spec (val)", "val results", "paper: val sat. / s (GPU)"],
        [[r["env"], r["label"], r["paper_method"] or "–", fmt(r["val"]), fmt(r["train"]), fmt(r["val_predicted"]),
          fmt(r["seconds_median"]), r["n_val"], paper_text(r["paper"])] for r in records])


def best_per_cell(records: list[dict]) -> dict[tuple, dict]:
    """(paper env, paper method) -> our record for it with the most val results (then first)."""
    out: dict[tuple, dict] = {}
    for r in records:
        key = (ENVS.get(str(r["env"]).lower()), r["paper_method"])
        if r["paper_method"] and r["val"] is not None and (key not in out or r["n_val"] > out[key]["n_val"]):
            out[key] = r
    return out


def paper_matrix(records: list[dict]) -> str:
    """The paper's layout (env rows, method columns): ours, then the paper's, per cell."""
    ours = best_per_cell(records)
    rows = []
    for env in ENVS.values():
        row = [env]
        for m in METHODS:
            mine, paper = ours.get((env, m)), HEADLINE.get((env, m))
            if mine:
                row.append(f"**{mine['val']:.2f} / {fmt(mine['seconds_median'], '.2g')} s** (paper {paper_text(paper)})")
            else:
                row.append(f"not run (paper {paper_text(paper)})" if paper else "–")
        rows.append(row)
    return markdown(["env", *METHODS], rows)


def missing_cells(records: list[dict]) -> list[str]:
    """The paper's (env, method) cells we have no val result for, as ``"Panda: CTG (paper ...)"``."""
    ours = best_per_cell(records)
    return [f"{env}: {m} (paper {paper_text(HEADLINE[env, m])})" for env in ENVS.values() for m in METHODS
            if (env, m) in HEADLINE and (env, m) not in ours]


def encoders_table(records: list[dict]) -> str:
    return markdown(["env", "backbone", "ODE steps", "encoder", "train satisfaction", "val satisfaction"],
                    [[r["env"], r["backbone"], r["ode_steps"], r["series"], fmt(r["train"]), fmt(r["val"])]
                     for r in records])


def templates_table(records: list[dict]) -> str:
    return markdown(["env", "method", *("I single", "II multi", "III sequential", "IV partial")],
                    [[r["env"], r["label"], *(fmt(r[t]) for t in TEMPLATES)] for r in records])


def ode_table(records: list[dict]) -> str:
    return markdown(["env", "method", "ODE steps", "train satisfaction", "val satisfaction", "paper: train / val"],
                    [[r["env"], r["series"], r["ode_steps"], fmt(r["train"]), fmt(r["val"]),
                      "–" if r["paper"] is None else f"{r['paper'][0]:.2f} / {r['paper'][1]:.2f}"] for r in records])


def ood_table(records: list[dict]) -> str:
    return markdown(["env", "method", "OOD k", "mean nodes per spec", "val satisfaction"],
                    [[r["env"], r["label"], r["ood"], fmt(r["nodes_mean"], ".1f"), fmt(r["val"])] for r in records])


def scenes_table(records: list[dict]) -> str:
    run = f"Run: `{records[0]['run']}`\n\n" if records else ""
    return run + markdown(["spec", "template", "best robustness", "satisfied", "formula"],
                    [[r["spec"], r["template"], fmt(r["best_rho"]), "yes" if r["satisfied"] else "no",
                      f"`{r['formula']}`"] for r in records])
