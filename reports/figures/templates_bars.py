"""Val satisfaction per template as grouped bars with intervals, one colour per method."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from reports import names, views
from reports.figures.common import ROMAN, Drawn, _bar_panel, _by_env, _finish_panels, _rate_bars, _skip


def templates_bars(rows: list[dict], out: Path) -> Drawn:
    """Per env, templates (I-IV) on x, one bar per method with its 95% interval (Wilson for a
    single run, clustered by specification for pooled seeds) as an error bar and ``n`` above it
    (a zero rate is a bar of no height under its interval and n); methods named and coloured as
    everywhere (:mod:`reports.names`), a variant of a method shown in the same colour hatched."""
    records = views.templates(rows)
    if not records:
        return _skip("templates_bars", "no OOD-free val results with per-template rates")
    envs = _by_env(records)
    most = max(len(v) for v in envs.values())
    fig = Figure(figsize=(max(6.0, 2.6 + 0.24 * most * len(views.TEMPLATES)), 3.0 * len(envs)))
    axes = fig.subplots(len(envs), 1, squeeze=False)[:, 0]
    x = np.arange(len(views.TEMPLATES))
    for ax, (env, recs) in zip(axes, envs.items()):
        width = min(0.86 / len(recs), 0.2)
        for i, r in enumerate(recs):
            at = x + (i - (len(recs) - 1) / 2) * width
            bars = [{"rate": r[t], "rate_ci": r[f"{t}_ci"], "rate_n": r[f"{t}_n"], "rate_shape": r.get(f"{t}_shape")}
                    for t in views.TEMPLATES]
            color = names.color(r)
            hatch = "///" if [v for v in names.variants(r) if v not in ("MLP",)] else None
            _rate_bars(ax, at, bars, "rate", width * 0.9, color, label=names.display_name(r), rotate=True, hatch=hatch)
            zero = [xi for xi, t in zip(at, views.TEMPLATES) if r[t] == 0]
            if zero:  # a zero rate has no bar: a stub of its colour says whose interval it is
                ax.scatter(zero, [0.0] * len(zero), marker="s", s=14, color=color, zorder=3, clip_on=False)
        ax.set_xticks(x, [ROMAN[t] for t in views.TEMPLATES], fontsize=8)
        ax.set_xlim(-0.5, len(views.TEMPLATES) - 0.5)
        _bar_panel(ax, env, "val satisfaction (95% CI)")
    return _finish_panels(fig, axes, len(axes), rows, out, "templates_bars", records)
