"""The main comparison: val satisfaction and runtime per env and method, the paper's beside."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from reports import names, views
from reports.figures.common import PAPER, Drawn, _by_env, _rate_bars, _scale_title, _skip, save
from reports.paper import paper_cell


def paper_ticks(recs: list[dict], which: int) -> tuple[list[tuple[int, float]], list[tuple[int, float]]]:
    """The paper's numbers beside bars ``recs`` (``which``: 0 satisfaction, 1 seconds):
    ([(bar, value)] where the run is the paper's method, [(bar, value)] where it stands in
    for it on another network, e.g. the MLP planner for TeLoGraF's U-Net)."""
    own = [(i, r["paper"][which]) for i, r in enumerate(recs) if r.get("paper")]
    variant = [paper_cell(r["env"], r.get("paper_variant")) if not r.get("paper") else None for r in recs]
    other = [(i, cell[which]) for i, cell in enumerate(variant) if cell]
    return own, other


def _paper_ticks(ax, recs: list[dict], which: int) -> list[float]:
    """Draw :func:`paper_ticks` (solid: the same method; hollow: on the paper's network, not
    ours) and a legend; -> the values drawn."""
    own, other = paper_ticks(recs, which)
    if own:
        ax.scatter(*zip(*own), marker="_", s=300, linewidths=2, color=PAPER, label="paper (GPU)", zorder=3)
    if other:
        ax.scatter(*zip(*other), marker="o", s=40, facecolors="none", edgecolors=PAPER, linewidths=1.5,
                   label="paper (GPU, its U-Net)", zorder=3)
    if (own or other) and which == 0:
        ax.legend(fontsize=7, loc="upper right")
    return [v for _, v in own + other]


def main_comparison(rows: list[dict], out: Path, hardware: str | None = None) -> Drawn:
    """Per env: val satisfaction (95% interval, n) and the median seconds per specification with
    its interquartile range (log scale, ``hardware`` named in the panel's title), one bar and
    point per method, coloured and named as everywhere (:mod:`reports.names`); the paper's
    numbers as red ticks (its GPU: its seconds are not comparable to ours), hollow circles where
    our run is on another network."""
    records = [r for r in views.main(rows) if r["val"] is not None]
    if not records:
        return _skip("main_comparison", "no OOD-free val results")
    envs = _by_env(records)
    width = max(6.0, 0.45 * max(len(v) for v in envs.values()) + 2)
    fig = Figure(figsize=(2 * width, 3.4 * len(envs)))
    axes = fig.subplots(len(envs), 2, squeeze=False)
    for (env, recs), (ax_sat, ax_sec) in zip(envs.items(), axes):
        x = np.arange(len(recs))
        labels = [names.display_name(r) for r in recs]
        colors = [names.color(r) for r in recs]
        _rate_bars(ax_sat, x, recs, "val", 0.8, colors)
        _paper_ticks(ax_sat, recs, 0)
        ax_sat.set_ylabel("val satisfaction (95% CI)")
        ax_sat.set_title(env, fontsize=9)
        seconds = np.array([r["seconds_median"] or np.nan for r in recs])
        iqr = [r.get("seconds_iqr") for r in recs]
        err = np.array([[s - q[0], q[1] - s] if q and not np.isnan(s) else [0.0, 0.0] for s, q in zip(seconds, iqr)]).T
        for xi, sec, e, color in zip(x, seconds, err.T, colors):
            ax_sec.errorbar([xi], [sec], yerr=[[max(e[0], 0)], [max(e[1], 0)]], fmt="o", ms=5, color=color, capsize=3)
        paper = _paper_ticks(ax_sec, recs, 1)
        ax_sec.set_yscale("log")
        shown = [v for v in list(seconds) + paper + [q[1] for q in iqr if q] if v and not np.isnan(v)]
        if shown:
            ax_sec.set_ylim(min(shown) / 2, max(shown) * 2.5)
        ax_sec.set_ylabel("s / spec: median, IQR (log)")
        ax_sec.set_title(f"{env}: ours on {hardware or 'hardware not declared'}; paper on its GPU", fontsize=8)
        for ax in (ax_sat, ax_sec):
            ax.set_xticks(x, labels, rotation=40, ha="right", fontsize=7)
            ax.set_xlim(-0.6, max(len(recs), 4) - 0.4)  # a panel of one bar keeps a bar's width
            ax.grid(axis="y", alpha=0.25, lw=0.5)
    _scale_title(fig, rows)
    fig.tight_layout()
    return Drawn("main_comparison", save(fig, out, "main_comparison"), records=records)
