"""Satisfaction against ODE steps, per series, with the paper's Dubins points."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reports import names, views
from reports.figures.common import Drawn, _bounds, _env_panels, _scale_title, _skip, _step_ticks, _yerr, save
from reports.paper import ODE_STEPS


def ode_steps(rows: list[dict], out: Path) -> Drawn:
    """Satisfaction against ODE steps (log x, the step counts as ticks), one colour per series
    (label less its steps) with a marker per step count: val solid with its 95% interval as a
    band, train dashed with its interval as error bars; the paper's Dubins TeLoGraF points as
    black crosses (val) and pluses (train)."""
    from matplotlib.lines import Line2D

    records = views.ode_steps(rows)
    if not records:
        return _skip("ode_steps", "no trained run evaluated at two or more ODE step counts")
    fig, panels = _env_panels(records)
    for ax, (env, recs) in panels:
        series: dict[str, list[dict]] = {}
        for r in recs:
            series.setdefault(r["series"], []).append(r)
        handles, shown = [], [r["ode_steps"] for r in recs]
        for name, points in series.items():
            # the method's name and colour as everywhere, its steps being the x axis
            row = {**points[0], "ode_steps": 100, "label": name}
            color, name = names.color(row), names.display_name(row, steps=False)
            steps = np.array([p["ode_steps"] for p in points], dtype=float)
            for split, style, marker in (("val", "-", "o"), ("train", "--", "s")):
                ys = np.array([p[split] if p[split] is not None else np.nan for p in points])
                if np.all(np.isnan(ys)):
                    continue
                ax.plot(steps, ys, style, marker=marker, ms=3.5, lw=1.3, color=color)
                bounds = _bounds(points, split)
                if bounds is None:
                    continue
                if split == "val":
                    ax.fill_between(steps, *bounds, color=color, alpha=0.15, lw=0)
                else:
                    ax.errorbar(steps, ys, yerr=_yerr(points, split), fmt="none", ecolor=color, elinewidth=0.8,
                                capsize=2, alpha=0.7)
            handles.append(Line2D([], [], color=color, marker="o", ms=3.5, label=name))
        if env == ODE_STEPS["env"]:
            pts = sorted(ODE_STEPS["points"].items())
            shown += [s for s, _ in pts]
            ax.scatter([s for s, _ in pts], [v for _, (_, v) in pts], marker="x", color="black", zorder=3)
            ax.scatter([s for s, _ in pts], [t for _, (t, _) in pts], marker="+", s=50, color="black", zorder=3)
            paper = f"paper {ODE_STEPS['method']}"
            handles += [Line2D([], [], color="black", marker="x", ls="none", label=f"{paper} val"),
                        Line2D([], [], color="black", marker="+", ls="none", label=f"{paper} train")]
        handles += [Line2D([], [], color="0.3", ls="-", label="val (band: 95% CI)"),
                    Line2D([], [], color="0.3", ls="--", label="train (bars: 95% CI)")]
        _step_ticks(ax, shown)
        ax.set_ylim(0, 1.05)
        ax.set_xlabel("sampling steps: flow's Euler steps, DDPM's strided steps (log scale)")
        ax.set_ylabel("satisfaction")
        ax.set_title(env, fontsize=9)
        ax.grid(alpha=0.25, lw=0.5)
        ax.legend(handles=handles, fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3,
                  frameon=False)  # below the panel: never over the curves
    _scale_title(fig, rows)
    fig.tight_layout()
    return Drawn("ode_steps", save(fig, out, "ode_steps"), records=records)
