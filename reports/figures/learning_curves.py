"""Learning curves: train and val loss per epoch of every trained run, from its logs."""

from __future__ import annotations

from pathlib import Path

from reports import curves
from reports.figures.common import Drawn, _finish_panels, _label_colors, _run_panels, _skip


def loss_kind(curve: dict) -> str:
    """What a run's loss is: ``DDPM loss`` (noise-prediction MSE) or ``flow-matching loss``."""
    return "DDPM loss" if curve.get("backbone") == "ddpm" else "flow-matching loss"


def runs_count(n: int) -> str:
    return f"{n} run" if n == 1 else f"{n} runs"


def learning_curves(rows: list[dict], out: Path) -> Drawn:
    """Train (dashed) and val (solid) loss per epoch of each trained run, from its
    ``logs/metrics.csv`` (:mod:`reports.curves`): one panel per sweep (else the folder holding
    the runs), env and loss (DDPM's and flow matching's apart), runs overlaid, one colour per label (seeds share it); log y where the
    losses span more than a factor of 5. Records: one per run with its losses."""
    from matplotlib.lines import Line2D
    from matplotlib.ticker import MaxNLocator

    found = curves.runs(rows)
    records = [c for c in found if c["train"] or c["val"]]
    if not records:
        if not found:
            return _skip("learning_curves", f"no trained run folder holds a {curves.METRICS.as_posix()} "
                         "(ablate fit writes one)")
        return _skip("learning_curves", f"the {len(found)} {curves.METRICS.as_posix()} file(s) found hold no "
                     "finite train/loss or val/loss with an epoch")
    panels: dict[tuple, list[dict]] = {}
    for c in records:  # DDPM's noise-prediction loss and flow matching's are different numbers
        panels.setdefault((c["group"], c["env"], loss_kind(c)), []).append(c)
    colors = _label_colors(list(dict.fromkeys(c["label"] for c in records)))
    fig, axes = _run_panels(len(panels))
    for ax, ((group, env, loss), runs) in zip(axes, panels.items()):
        losses = []
        for c in runs:
            for split, style in (("val", "-"), ("train", "--")):
                if c[split]:
                    epochs, values = zip(*c[split].items())
                    ax.plot(epochs, values, style, color=colors[c["label"]], lw=1.2, alpha=0.85,
                            marker="o" if len(epochs) <= 30 else None, ms=2.5)
                    losses += values
        if min(losses) > 0 and max(losses) > 5 * min(losses):
            ax.set_yscale("log")
        labels = list(dict.fromkeys(c["label"] for c in runs))
        handles = [Line2D([], [], color=colors[name], lw=1.5,
                          label=f"{name} ({runs_count(sum(c['label'] == name for c in runs))})") for name in labels]
        handles += [Line2D([], [], color="0.3", ls="-", label="val"),
                    Line2D([], [], color="0.3", ls="--", label="train")]
        ax.legend(handles=handles, fontsize=6.5)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("epoch")
        ax.set_ylabel("loss" + (" (log scale)" if ax.get_yscale() == "log" else ""))
        ax.set_title(f"{group}: {env}, {loss}", fontsize=9)
        ax.grid(alpha=0.25, lw=0.5)
    return _finish_panels(fig, axes, len(panels), rows, out, "learning_curves", records)
