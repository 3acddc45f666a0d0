"""The paper's figures, rebuilt from the tidy table (rows of :data:`reports.gather.COLUMNS`).

One function per figure; each takes the rows and an output folder, writes ``<name>.pdf`` and
``<name>.png`` there and returns a :class:`Drawn`: the paths and the records drawn (see
:mod:`reports.views`), or ``paths=None`` and the reason when its data is absent. Matplotlib's
object API (``Figure``) is used, so no GUI backend or global pyplot state is involved.

Satisfaction bars carry their 95% Wilson interval as an error bar and ``n=N`` (the trials
the rate is over) above it; the templates radar has no bars (drawn radially they cover each
other): ``templates_bars`` draws the same numbers as grouped bars with them. The ODE-step
curves draw their intervals as bands (val) and error bars (train); the learning curves are
read from the runs' ``logs/metrics.csv`` (:mod:`reports.curves`), not from the tidy table.
Figures are drawn from the rows they are given: :func:`reports.build.build` gives each one
scale (:func:`reports.views.at_scale`), named in the figure's title.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from reports import curves, views
from reports.io import save_figure
from reports.paper import ODE_STEPS, paper_cell

PAPER = "tab:red"  # the paper's numbers
ROMAN = {"single": "I single", "multi": "II multi", "sequential": "III sequential", "partial": "IV partial"}


@dataclass
class Drawn:
    name: str
    paths: list[Path] | None  # [pdf, png], None when skipped
    reason: str = ""  # why it was skipped
    records: list = field(default_factory=list)  # the data drawn
    scale: str | None = None  # the scale of the runs drawn (None: not chosen, e.g. classical methods only)


def _skip(name: str, reason: str) -> Drawn:
    return Drawn(name, None, reason)


def _by_env(records: list[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for r in records:
        out.setdefault(r["env"], []).append(r)
    return out


def _errors(values: list, cis: list) -> np.ndarray:
    """(2, N) distances from each value to its interval's ends (0 without one)."""
    err = np.zeros((2, len(values)))
    for i, (v, ci) in enumerate(zip(values, cis)):
        if ci and v is not None:
            err[:, i] = max(v - ci[0], 0.0), max(ci[1] - v, 0.0)
    return err


def _yerr(recs: list[dict], name: str) -> np.ndarray:
    return _errors([r.get(name) for r in recs], [r.get(f"{name}_ci") for r in recs])


def _rate_bars(ax, x, recs: list[dict], name: str, width: float, color: str, label: str | None = None,
               rotate: bool = False) -> None:
    """Bars of a rate with their intervals as error bars and ``n=N`` above each."""
    values = np.array([r[name] if r.get(name) is not None else np.nan for r in recs])
    ax.bar(x, values, width, yerr=_yerr(recs, name), color=color, label=label,
           error_kw={"elinewidth": 1.0, "capsize": 3, "capthick": 1.0, "ecolor": "0.2"})
    for xi, r, v in zip(x, recs, values):
        if r.get(f"{name}_n") and not np.isnan(v):
            top = r[f"{name}_ci"][1] if r.get(f"{name}_ci") else v
            ax.text(xi, top + 0.02, f"n={r[f'{name}_n']}", ha="center", va="bottom", fontsize=6.5,
                    rotation=90 if rotate else 0)
    ax.set_ylim(0, 1.25 if rotate else 1.14)
    ax.set_yticks(np.linspace(0, 1, 6))


def _scale_title(fig: Figure, rows: list[dict]) -> None:
    """The scale(s) of the rows drawn, as the figure's title."""
    present = views.scales(rows)
    if present:
        fig.suptitle(f"scale={', '.join(present)}" + ("" if len(present) == 1 else " (mixed!)"), fontsize=8)


def _label_colors(labels: list[str]) -> dict[str, tuple]:
    """One colour per label, in order (tab10, tab20 beyond ten labels)."""
    from matplotlib import colormaps

    cmap = colormaps["tab10" if len(labels) <= 10 else "tab20"]
    return {label: cmap(i % cmap.N) for i, label in enumerate(labels)}


def _env_panels(records: list[dict]) -> tuple[Figure, list]:
    """A figure with one panel per env: (figure, [(axes, (env, records)), ...])."""
    envs = _by_env(records)
    fig = Figure(figsize=(5.0 * len(envs), 3.6))
    axes = fig.subplots(1, len(envs), squeeze=False)[0]
    return fig, list(zip(axes, envs.items()))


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


def main_comparison(rows: list[dict], out: Path) -> Drawn:
    """Per env: val satisfaction and median seconds per spec (log scale), one bar per label;
    the paper's numbers as red ticks, hollow circles where our run is on another network."""
    records = [r for r in views.main(rows) if r["val"] is not None]
    if not records:
        return _skip("main_comparison", "no OOD-free val results")
    envs = _by_env(records)
    width = max(6.0, 0.45 * max(len(v) for v in envs.values()) + 2)
    fig = Figure(figsize=(2 * width, 3.2 * len(envs)))
    axes = fig.subplots(len(envs), 2, squeeze=False)
    for (env, recs), (ax_sat, ax_sec) in zip(envs.items(), axes):
        x = np.arange(len(recs))
        labels = [r["label"] for r in recs]
        _rate_bars(ax_sat, x, recs, "val", 0.8, "tab:blue")
        _paper_ticks(ax_sat, recs, 0)
        ax_sat.set_ylabel("val satisfaction (95% CI)")
        seconds = [r["seconds_median"] or np.nan for r in recs]
        ax_sec.bar(x, seconds, color="tab:orange")
        for xi, r, sec in zip(x, recs, seconds):
            if r.get("val_n") and not np.isnan(sec):
                ax_sec.text(xi, sec * 1.08, f"n={r['val_n']}", ha="center", va="bottom", fontsize=6.5)
        paper = _paper_ticks(ax_sec, recs, 1)
        ax_sec.set_yscale("log")
        shown = [v for v in seconds + paper if v and not np.isnan(v)]
        if shown:  # room above the tallest bar for its n
            ax_sec.set_ylim(min(shown) / 2, max(shown) * 2.5)
        ax_sec.set_ylabel("median s / spec")
        for ax in (ax_sat, ax_sec):
            ax.set_title(env, fontsize=9)
            ax.set_xticks(x, labels, rotation=40, ha="right", fontsize=7)
            ax.set_xlim(-0.6, max(len(recs), 4) - 0.4)  # a panel of one bar keeps a bar's width
    _scale_title(fig, rows)
    fig.tight_layout()
    return Drawn("main_comparison", save_figure(fig, out, "main_comparison"), records=records)


def encoders(rows: list[dict], out: Path) -> Drawn:
    """Train vs val satisfaction per encoder, one panel per (env, backbone)."""
    records = views.encoders(rows)
    if not records:
        return _skip("encoders", "no trained runs without OOD or refinement")
    panels: dict[tuple, list[dict]] = {}
    for r in records:
        panels.setdefault((r["env"], r["backbone"], r["ode_steps"]), []).append(r)
    fig = Figure(figsize=(max(4.0, 0.9 * max(len(v) for v in panels.values()) + 1.5) * min(len(panels), 3),
                          3.0 * -(-len(panels) // 3)))
    axes = fig.subplots(-(-len(panels) // 3), min(len(panels), 3), squeeze=False).ravel()
    for ax, ((env, backbone, steps), recs) in zip(axes, panels.items()):
        x = np.arange(len(recs))
        for offset, split, color in ((-0.2, "train", "tab:gray"), (0.2, "val", "tab:blue")):
            _rate_bars(ax, x + offset, recs, split, 0.4, color, label=split, rotate=True)
        ax.set_xticks(x, [r["series"] for r in recs], rotation=30, ha="right", fontsize=7)
        ax.set_xlim(-0.8, len(recs) - 0.2)
        ax.set_title(f"{env}: {backbone} ({steps} steps)", fontsize=9)
        ax.set_ylabel("satisfaction (95% CI)")
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    fig.legend(*axes[0].get_legend_handles_labels(), fontsize=7, loc="upper right", ncol=2)
    _scale_title(fig, rows)
    fig.tight_layout()
    return Drawn("encoders", save_figure(fig, out, "encoders"), records=records)


def templates(rows: list[dict], out: Path) -> Drawn:
    """Per env, a radar of val satisfaction per template (I-IV), one polygon per label (markers
    on its corners; the colours of :func:`templates_bars`, which draws the same numbers as bars)."""
    records = views.templates(rows)
    if not records:
        return _skip("templates", "no OOD-free val results with per-template rates")
    envs = _by_env(records)
    most = max(len(v) for v in envs.values())
    fig = Figure(figsize=(4.6 * len(envs), 4.2 + 0.14 * most))
    angles = np.linspace(0, 2 * np.pi, len(views.TEMPLATES), endpoint=False)
    colors = _label_colors(list(dict.fromkeys(r["label"] for r in records)))  # as in templates_bars
    for i, (env, recs) in enumerate(envs.items()):
        ax = fig.add_subplot(1, len(envs), i + 1, projection="polar")
        for r in recs:
            values = np.array([r[t] if r[t] is not None else np.nan for t in views.TEMPLATES])
            ax.plot(np.append(angles, angles[0]), np.append(values, values[0]), lw=1.2, marker="o", ms=3,
                    alpha=0.85, color=colors[r["label"]], label=r["label"])
        ax.set_xticks(angles, [ROMAN[t] for t in views.TEMPLATES], fontsize=7)
        ax.set_ylim(0, 1)
        ax.set_rlabel_position(112)
        ax.tick_params(axis="y", labelsize=6)
        ax.set_title(env, fontsize=9, pad=14)
        ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.08))
    _scale_title(fig, rows)
    fig.tight_layout()
    return Drawn("templates", save_figure(fig, out, "templates"), records=records)


def templates_bars(rows: list[dict], out: Path) -> Drawn:
    """The radar's numbers as grouped bars, readable where its lines overlap or are zero: per
    env, templates (I-IV) on x, one bar per label with its 95% Wilson interval as an error bar
    and ``n=N`` above it (a zero rate is a bar of no height under its interval and n)."""
    records = views.templates(rows)
    if not records:
        return _skip("templates_bars", "no OOD-free val results with per-template rates")
    envs = _by_env(records)
    most = max(len(v) for v in envs.values())
    colors = _label_colors(list(dict.fromkeys(r["label"] for r in records)))
    fig = Figure(figsize=(max(6.0, 2.6 + 0.24 * most * len(views.TEMPLATES)), 3.0 * len(envs)))
    axes = fig.subplots(len(envs), 1, squeeze=False)[:, 0]
    x = np.arange(len(views.TEMPLATES))
    for ax, (env, recs) in zip(axes, envs.items()):
        width = min(0.86 / len(recs), 0.2)
        for i, r in enumerate(recs):
            at = x + (i - (len(recs) - 1) / 2) * width
            bars = [{"rate": r[t], "rate_ci": r[f"{t}_ci"], "rate_n": r[f"{t}_n"]} for t in views.TEMPLATES]
            _rate_bars(ax, at, bars, "rate", width * 0.9, colors[r["label"]], label=r["label"], rotate=True)
            zero = [xi for xi, t in zip(at, views.TEMPLATES) if r[t] == 0]
            if zero:  # a zero rate has no bar: a stub of its colour says whose interval it is
                ax.scatter(zero, [0.0] * len(zero), marker="s", s=14, color=colors[r["label"]], zorder=3,
                           clip_on=False)
        ax.set_xticks(x, [ROMAN[t] for t in views.TEMPLATES], fontsize=8)
        ax.set_xlim(-0.5, len(views.TEMPLATES) - 0.5)
        _bar_panel(ax, env, "val satisfaction (95% CI)")
    return _finish_panels(fig, axes, len(axes), rows, out, "templates_bars", records)


def _bar_panel(ax, env: str, ylabel: str) -> None:
    """Label, title, grid and legend (outside, right) of one env's panel of bars."""
    ax.set_ylabel(ylabel)
    ax.set_title(env, fontsize=9)
    ax.grid(axis="y", alpha=0.25, lw=0.5)
    ax.set_axisbelow(True)
    ax.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)


def _run_panels(n: int) -> tuple[Figure, list]:
    """A figure of ``n`` panels, up to three a row (the per-run curve figures)."""
    cols = min(n, 3)
    fig = Figure(figsize=(5.2 * cols, 3.6 * -(-n // cols)))
    return fig, fig.subplots(-(-n // cols), cols, squeeze=False).ravel()


def _finish_panels(fig: Figure, axes, used: int, rows: list[dict], out: Path, name: str, records: list) -> Drawn:
    """Hide the unused panels, title the scale, lay out and save the figure ``name``."""
    for ax in axes[used:]:
        ax.set_visible(False)
    _scale_title(fig, rows)
    fig.tight_layout()
    return Drawn(name, save_figure(fig, out, name), records=records)


def learning_curves(rows: list[dict], out: Path) -> Drawn:
    """Train (dashed) and val (solid) loss per epoch of each trained run, from its
    ``logs/metrics.csv`` (:mod:`reports.curves`): one panel per sweep (else the folder holding
    the runs) and env, runs overlaid, one colour per label (seeds share it); log y where the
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
    for c in records:
        panels.setdefault((c["group"], c["env"]), []).append(c)
    colors = _label_colors(list(dict.fromkeys(c["label"] for c in records)))
    fig, axes = _run_panels(len(panels))
    for ax, ((group, env), runs) in zip(axes, panels.items()):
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
                          label=f"{name} ({sum(c['label'] == name for c in runs)} runs)") for name in labels]
        handles += [Line2D([], [], color="0.3", ls="-", label="val"),
                    Line2D([], [], color="0.3", ls="--", label="train")]
        ax.legend(handles=handles, fontsize=6.5)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("epoch")
        ax.set_ylabel("loss" + (" (log scale)" if ax.get_yscale() == "log" else ""))
        ax.set_title(f"{group}: {env}", fontsize=9)
        ax.grid(alpha=0.25, lw=0.5)
    return _finish_panels(fig, axes, len(panels), rows, out, "learning_curves", records)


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


def _step_ticks(ax, steps) -> None:
    """Log x with exactly the step counts drawn as its ticks, written out (no 10^k, no minor ticks)."""
    ticks = sorted({int(s) for s in steps if s})
    ax.set_xscale("log")
    if not ticks:
        return
    ax.set_xticks(ticks, [str(t) for t in ticks], fontsize=7)
    ax.set_xticks([], minor=True)
    ax.set_xlim(ticks[0] / 1.35, ticks[-1] * 1.35)


def _bounds(points: list[dict], name: str) -> tuple[np.ndarray, np.ndarray] | None:
    """The interval ends of a rate over points (None where no point has one; NaN where one lacks it)."""
    cis = [p.get(f"{name}_ci") for p in points]
    if not any(cis):
        return None
    return (np.array([c[0] if c else np.nan for c in cis]), np.array([c[1] if c else np.nan for c in cis]))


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
        for k, (name, points) in enumerate(series.items()):
            color = f"C{k % 10}"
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
        ax.set_xlabel("ODE steps (log scale)")
        ax.set_ylabel("satisfaction")
        ax.set_title(env, fontsize=9)
        ax.grid(alpha=0.25, lw=0.5)
        ax.legend(handles=handles, fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3,
                  frameon=False)  # below the panel: never over the curves
    _scale_title(fig, rows)
    fig.tight_layout()
    return Drawn("ode_steps", save_figure(fig, out, "ode_steps"), records=records)


def ood(rows: list[dict], out: Path) -> Drawn:
    """Val satisfaction against mean nodes per specification, one line per label (encoder),
    points annotated with the OOD k, each with its 95% Wilson interval as an error bar."""
    records = views.ood(rows)
    if not records:
        return _skip("ood", "no label evaluated at two or more OOD k values (with eval csv)")
    fig, panels = _env_panels(records)
    for ax, (env, recs) in panels:
        lines: dict[str, list[dict]] = {}
        for r in recs:
            lines.setdefault(r["label"], []).append(r)
        for name, points in lines.items():
            points = sorted(points, key=lambda p: p["nodes_mean"])
            line, = ax.plot([p["nodes_mean"] for p in points], [p["val"] for p in points], marker="o", ms=3,
                            label=name)
            ax.errorbar([p["nodes_mean"] for p in points], [p["val"] for p in points], yerr=_yerr(points, "val"),
                        fmt="none", ecolor=line.get_color(), elinewidth=0.8, capsize=2, alpha=0.7)
            for p in points:
                ax.annotate(f"k={p['ood']}", (p["nodes_mean"], p["val"]), fontsize=6,
                            xytext=(2, 3), textcoords="offset points")
        ax.set_ylim(0, 1.05)
        ax.set_xlabel("mean nodes per specification")
        ax.set_ylabel("val satisfaction")
        ax.set_title(env, fontsize=9)
        ax.legend(fontsize=6)
    _scale_title(fig, rows)
    fig.tight_layout()
    return Drawn("ood", save_figure(fig, out, "ood"), records=records)


def scenes(root: Path, out: Path, choice: Path | None = None) -> Drawn:
    """The example scenes of one scenes file (``choice``: a file or a run folder; default the
    newest ``scenes*.json`` under ``root``, see :mod:`reports.scenes`), each drawn by its env
    with its best planned trajectories and, for simulated envs, the executed path (dashed
    black); records: spec, template, formula, best robustness, satisfied, executed, run."""
    import envs
    from ablate.stl import parse
    from reports.scenes import HOW, pick, read_scenes

    path = pick(root, choice)
    if path is None:
        return _skip("scenes", f"no scenes file (scenes*.json) under {choice or root}; {HOW}")
    try:
        found = read_scenes(path)
        env = envs.make(found.env)
        formulas = [parse(s.formula) for s in found.scenes]
    except ValueError as exc:  # a file that is not a scenes file, an unknown env, bad STL text
        return _skip("scenes", f"could not draw {path}: {exc}")
    cols = min(len(found.scenes), 4)
    rows = -(-len(found.scenes) // cols)
    fig = Figure(figsize=(3.2 * cols, 3.4 * rows))
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, s, formula in zip(axes, found.scenes, formulas):
        verdict = "satisfied" if s.satisfied else "violated"
        what = "executed rho" if s.executed is not None else "rho"
        env.draw(ax, formula, s.planned, x0=s.x0, title=f"{s.template} #{s.spec}: {what} {s.best_rho:.2f} ({verdict})")
        if s.executed is not None:
            ax.plot(s.executed[:, 0], s.executed[:, 1], color="black", ls="--", lw=1.4)
            ax.plot(s.executed[-1, 0], s.executed[-1, 1], "kx", ms=5)
    for ax in axes[len(found.scenes):]:
        ax.set_visible(False)
    executed = any(s.executed is not None for s in found.scenes)
    fig.suptitle(f"{Path(found.run).name} ({path.name})" + ("; dashed black: executed in the simulator"
                                                            if executed else ""), fontsize=8)
    fig.tight_layout()
    records = [{"spec": s.spec, "template": s.template, "formula": s.formula, "best_rho": s.best_rho,
                "satisfied": s.satisfied, "executed": s.executed is not None, "run": found.run,
                "file": str(path)} for s in found.scenes]
    return Drawn("scenes", save_figure(fig, out, "scenes"), records=records)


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
        names = [r["label"] + ("" if r["split"] == "val" else f" ({r['split']})") for r in recs]
        ax.set_xticks(x, names, rotation=30, ha="right", fontsize=7)
        _bar_panel(ax, env, "satisfaction (95% CI)")
    return _finish_panels(fig, axes, len(axes), rows, out, "all_specs", records)


FIGURES = {"main_comparison": main_comparison, "encoders": encoders, "templates": templates,
           "templates_bars": templates_bars, "ode_steps": ode_steps, "ood": ood,
           "learning_curves": learning_curves, "satisfaction_curves": satisfaction_curves}  # the data figures; scenes reads its own files
