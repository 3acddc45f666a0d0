"""Satisfaction against epochs trained, from the evaluations of learning-curve snapshots."""

from __future__ import annotations

from pathlib import Path

from reports import curves
from reports.figures.common import Drawn, _finish_panels, _label_colors, _run_panels, _skip


def satisfaction_curves(rows: list[dict], out: Path) -> Drawn:
    """Satisfaction (train dashed, val solid, 95% Wilson error bars) against epochs trained, for the
    runs whose learning-curve snapshots were evaluated (:func:`reports.curves.satisfaction`):
    one panel per sweep (else folder) and env, one colour per run. Records: one per run."""
    records = [c for c in curves.satisfaction(rows) if c.get("train") or c.get("val")]
    if not records:
        return _skip("satisfaction_curves", "no run has evaluations of its snapshots "
                     "(fit with trainer.snapshot_every_n_epochs=N, then ablate eval run=DIR checkpoint=epoch-NNNN)")
    panels: dict[tuple, list[dict]] = {}
    for c in records:
        panels.setdefault((c["group"], c["env"]), []).append(c)
    colors = _label_colors([f"{c['label']} ({c['run']})" for c in records])
    fig, axes = _run_panels(len(panels))
    for ax, ((group, env), runs) in zip(axes, panels.items()):
        for c in runs:
            color = colors[f"{c['label']} ({c['run']})"]
            for split, style in (("val", "-"), ("train", "--")):
                if not c.get(split):
                    continue
                epochs = list(c[split])
                rates = [c[split][e][0] for e in epochs]
                low = [r - c[split][e][1][0] for r, e in zip(rates, epochs)]
                high = [c[split][e][1][1] - r for r, e in zip(rates, epochs)]
                shift = 0.006 * (max(epochs) or 1) * (1 if split == "val" else -1)  # train and val side by side
                ax.errorbar([e + shift for e in epochs], rates, yerr=[low, high], fmt=style,
                            marker="o" if split == "val" else "s", ms=3.5, color=color, lw=1.3, capsize=2.5,
                            elinewidth=0.9, label=f"{c['label']} ({c['run']}), {split}")
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("epochs trained")
        ax.set_ylabel("satisfaction")
        ax.set_title(f"{group}: {env}", fontsize=9)
        ax.legend(fontsize=6)
        ax.grid(alpha=0.25, lw=0.5)
    return _finish_panels(fig, axes, len(panels), rows, out, "satisfaction_curves", records)
