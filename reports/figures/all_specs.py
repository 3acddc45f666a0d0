"""Every specification against the solved ones: satisfaction under both protocols, per method."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from reports import names, views
from reports.figures.common import Drawn, _bar_panel, _by_env, _finish_panels, _rate_bars, _skip


def all_specs(rows: list[dict], out: Path) -> Drawn:
    """Per env, each method's satisfaction over the specifications with a demonstration (its
    best start) beside its satisfaction over every specification (its own start), with 95%
    Wilson intervals and n (:func:`reports.views.all_specs`); ``rows``: every evaluation."""
    records = views.all_specs(rows)
    if not records:
        return _skip("all_specs", "no eval.specs=all results (`ablate eval ... specs=all`)")
    envs = _by_env(records)
    most = max(len(v) for v in envs.values())
    fig = Figure(figsize=(max(6.0, 2.0 + 0.9 * most), 3.0 * len(envs)))
    axes = fig.subplots(len(envs), 1, squeeze=False)[:, 0]
    for ax, (env, recs) in zip(axes, envs.items()):
        x = np.arange(len(recs))
        _rate_bars(ax, x - 0.2, recs, "solved", 0.38, "tab:blue", label="with a demonstration, its best start")
        _rate_bars(ax, x + 0.2, recs, "all", 0.38, "tab:orange", label="every specification, its own start")
        shown = [names.display_name(r) + ("" if r["split"] == "val" else f" ({r['split']})") for r in recs]
        ax.set_xticks(x, shown, rotation=30, ha="right", fontsize=7)
        _bar_panel(ax, env, "satisfaction (95% CI)")
    return _finish_panels(fig, axes, len(axes), rows, out, "all_specs", records)
