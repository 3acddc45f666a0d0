"""OOD specifications: per env, each series' paired change in val satisfaction from k = 0
against k, and each encoder's change minus the reference encoder's (the interaction), with
clustered 95% intervals, every series at the same k."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from reports import names, paired, paired_ood, views
from reports.figures.common import Drawn, _scale_title, _skip, save

DODGE = 0.12  # series side by side around each k, so that their intervals do not cover each other


def _row(r: dict, encoder_key: str = "encoder") -> dict:
    return {"method": r.get("method") or "flow", "encoder": r.get(encoder_key), "ode_steps": r.get("ode_steps"),
            "label": r.get("label")}


def _series(ax, groups: dict[str, list[dict]], colors: dict[str, str]) -> None:
    """Points with interval bars at k (dodged per series), joined per series."""
    for i, (name, points) in enumerate(groups.items()):
        shift = (i - (len(groups) - 1) / 2) * DODGE
        points = sorted(points, key=lambda p: p["ood"])
        ks = np.array([p["ood"] for p in points], dtype=float) + shift
        diffs = np.array([p["diff"] for p in points])
        err = np.array([[p["diff"] - (p["diff_low"] if p["diff_low"] is not None else p["diff"]),
                         (p["diff_high"] if p["diff_high"] is not None else p["diff"]) - p["diff"]] for p in points]).T
        seeds = max(p["seeds"] for p in points)
        ax.errorbar(ks, diffs, yerr=err, fmt="-o", ms=3.5, lw=1.1, capsize=2, elinewidth=0.9, color=colors[name],
                    label=f"{name} ({seeds} seed{'s' if seeds > 1 else ''})")


def _finish(ax, ks: list[int], title: str, ylabel: str) -> None:
    ax.axhline(0, color="0.3", lw=0.8)
    ax.set_xticks(ks, [str(k) for k in ks])
    ax.set_xlabel("OOD k (copies of and/or operands)")
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_title(title, fontsize=8.5)
    ax.grid(alpha=0.25, lw=0.5)
    ax.legend(fontsize=6, loc="lower left")


def ood(rows: list[dict], out: Path) -> Drawn:
    """Per env two panels: the change from k = 0 of every series (:func:`reports.paired.ood`)
    and, where two encoders share a setting, each encoder's interaction with the reference
    encoder (:func:`reports.paired_ood.interactions`)."""
    changes = [r for r in paired.ood(rows) if r["split"] == "val"]
    inter = [r for r in paired_ood.interactions(rows) if r["split"] == "val" and r["contrast"] == "interaction"]
    if not changes:
        return _skip("ood", "no series evaluated at OOD k > 0 and k = 0 (with eval csv)")
    envs = list(dict.fromkeys(r["env"] for r in changes))
    fig = Figure(figsize=(11.0, 3.8 * len(envs)))
    axes = fig.subplots(len(envs), 2, squeeze=False)
    for (ax_change, ax_inter), env in zip(axes, envs):
        mine = [r for r in changes if r["env"] == env]
        ks = sorted({r["ood"] for r in mine})
        groups: dict[str, list[dict]] = {}
        colors: dict[str, str] = {}
        for r in mine:
            row = _row(r)
            name = names.display_name(row)
            groups.setdefault(name, []).append(r)
            colors[name] = names.color(row)
        _series(ax_change, groups, colors)
        _finish(ax_change, ks, f"{env}: change from k = 0 (same specifications)", "val satisfaction at k - at k = 0")
        theirs = [r for r in inter if r["env"] == env]
        if not theirs:
            ax_inter.set_visible(False)
            continue
        groups, colors = {}, {}
        for r in theirs:
            name = names.display_name(_row(r))
            groups.setdefault(name, []).append(r)
            colors[name] = names.color(_row(r))
        _series(ax_inter, groups, colors)
        refs = sorted({names.method_name(_row(r, "reference")) for r in theirs})
        _finish(ax_inter, sorted({r["ood"] for r in theirs}),
                f"{env}: change minus the reference's ({', '.join(refs)} of the same sweep and seeds)",
                "interaction: (at k - at 0) - reference's")
    _scale_title(fig, rows)
    fig.tight_layout()
    # records: the rates and formula sizes per k (reports.views.ood), the table under the figure;
    # the changes drawn are the paired tables' (reports.paired.ood, reports.paired_ood)
    return Drawn("ood", save(fig, out, "ood"), records=views.ood(rows))
