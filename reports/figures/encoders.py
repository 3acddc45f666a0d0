"""The encoder comparison as a forest plot: each encoder's paired difference in satisfaction
from the reference encoder (GCN), with its clustered 95% interval, one panel per env and
protocol (split, method, steps); OOD-free, refined plans left out."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from reports import names, paired, views
from reports.figures.common import Drawn, _scale_title, _skip, save
from reports.stats import MARGIN


def _name(r: dict, reference: bool = False) -> str:
    row = {"method": r["method"], "encoder": r["reference" if reference else "encoder"], "ode_steps": r["ode_steps"],
           "label": r["reference_label" if reference else "label"]}
    return names.display_name(row)


def encoders(rows: list[dict], out: Path) -> Drawn:
    """Per (env, split, method, ODE steps, reference run): one row per encoder, its difference from the
    reference as a point with its interval (:mod:`reports.paired`: a bootstrap over
    specifications, each with all its seeds), the equivalence margin shaded, n as
    specifications x seeds beside it."""
    records = [r for r in paired.paired(rows) if not r["ood"] and not r["refine_steps"]]
    if not records:
        return _skip("encoders", "no two encoders evaluated at the same settings with eval csv files")
    panels: dict[tuple, list[dict]] = {}
    for r in records:
        panels.setdefault((r["env"], r["split"] != "val", r["split"], r["method"], r["ode_steps"], r["reference_label"]),
                          []).append(r)
    keys = sorted(panels)
    most = max(len(v) for v in panels.values())
    fig = Figure(figsize=(5.2 * min(len(keys), 2), (1.0 + 0.42 * most) * -(-len(keys) // 2) + 0.6))
    axes = fig.subplots(-(-len(keys) // 2), min(len(keys), 2), squeeze=False).ravel()
    for ax, key in zip(axes, keys):
        recs = panels[key]
        env, _, split, method, steps, _ = key
        y = np.arange(len(recs))[::-1]
        ax.axvspan(-MARGIN, MARGIN, color="0.92", zorder=0, label=f"+-{MARGIN:g} (equivalence margin)")
        ax.axvline(0, color="0.3", lw=0.8)
        for yi, r in zip(y, recs):
            color = names.color({"method": r["method"], "encoder": r["encoder"], "ode_steps": r["ode_steps"]})
            lo, hi = r["diff_low"], r["diff_high"]
            if lo is not None:
                ax.plot([lo, hi], [yi, yi], color=color, lw=2, solid_capstyle="butt")
            ax.plot(r["diff"], yi, "o", color=color, ms=6)
            n = f"{r['specs']}x{r['seeds']}" if r["seeds"] > 1 else f"{r['n_pairs']}"
            ax.annotate(f"{r['diff']:+.3f}  n={n}", (hi if hi is not None else r["diff"], yi), xytext=(4, 0),
                        textcoords="offset points", va="center", fontsize=6.5)
        ax.set_yticks(y, [_name(r) for r in recs], fontsize=7.5)
        ax.set_ylim(-0.7, len(recs) - 0.3)
        ref = _name(recs[0], reference=True)
        ax.set_title(f"{env}, {split}: minus {ref} (rate {recs[0]['reference_rate']:.2f})", fontsize=8.5)
        ax.set_xlabel("difference in satisfaction (95% CI, clustered by specification)", fontsize=7.5)
        span = max(0.1, *(abs(v) for r in recs for v in (r["diff_low"] or 0, r["diff_high"] or 0)))
        ax.set_xlim(-span * 1.15, span * 1.6)
        ax.grid(axis="x", alpha=0.25, lw=0.5)
    for ax in axes[len(keys):]:
        ax.set_visible(False)
    axes[0].legend(fontsize=6.5, loc="lower right")
    _scale_title(fig, rows)
    fig.tight_layout()
    # records: the per-encoder rates (reports.views.encoders), the table under the figure; the
    # differences drawn are the paired table's (reports.paired), which the report prints with its tests
    return Drawn("encoders", save(fig, out, "encoders"), records=views.encoders(rows))
