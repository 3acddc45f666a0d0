"""The paper's figures, rebuilt from the tidy table (rows of :data:`reports.gather.COLUMNS`).

One function per figure; each takes the rows and an output folder, writes ``<name>.pdf`` and
``<name>.png`` there and returns a :class:`Drawn`: the paths and the records drawn (see
:mod:`reports.views`), or ``paths=None`` and the reason when its data is absent. Matplotlib's
object API (``Figure``) is used, so no GUI backend or global pyplot state is involved.

Satisfaction bars carry their 95% Wilson interval as an error bar and ``n=N`` (the trials
the rate is over) above it; the templates radar has no bars (its intervals are in its table:
drawn radially they cover each other).
Figures are drawn from the rows they are given: :func:`reports.build.build` gives each one
scale (:func:`reports.views.at_scale`), named in the figure's title.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from reports import views
from reports.io import save_figure
from reports.paper import ODE_STEPS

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


def _env_panels(records: list[dict]) -> tuple[Figure, list]:
    """A figure with one panel per env: (figure, [(axes, (env, records)), ...])."""
    envs = _by_env(records)
    fig = Figure(figsize=(5.0 * len(envs), 3.6))
    axes = fig.subplots(1, len(envs), squeeze=False)[0]
    return fig, list(zip(axes, envs.items()))


def main_comparison(rows: list[dict], out: Path) -> Drawn:
    """Per env: val satisfaction and median seconds per spec (log scale), one bar per label;
    the paper's numbers as black ticks."""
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
        paper = [(i, r["paper"][0]) for i, r in enumerate(recs) if r["paper"]]
        if paper:
            ax_sat.scatter(*zip(*paper), marker="_", s=300, linewidths=2, color=PAPER, label="paper (GPU)", zorder=3)
            ax_sat.legend(fontsize=7, loc="upper right")
        ax_sat.set_ylabel("val satisfaction (95% CI)")
        seconds = [r["seconds_median"] or np.nan for r in recs]
        ax_sec.bar(x, seconds, color="tab:orange")
        for xi, r, sec in zip(x, recs, seconds):
            if r.get("val_n") and not np.isnan(sec):
                ax_sec.text(xi, sec * 1.08, f"n={r['val_n']}", ha="center", va="bottom", fontsize=6.5)
        paper = [(i, r["paper"][1]) for i, r in enumerate(recs) if r["paper"]]
        if paper:
            ax_sec.scatter(*zip(*paper), marker="_", s=300, linewidths=2, color=PAPER, label="paper (GPU)", zorder=3)
        ax_sec.set_yscale("log")
        shown = [v for v in seconds + [p for _, p in paper] if v and not np.isnan(v)]
        if shown:  # room above the tallest bar for its n
            ax_sec.set_ylim(min(shown) / 2, max(shown) * 2.5)
        ax_sec.set_ylabel("median s / spec")
        for ax in (ax_sat, ax_sec):
            ax.set_title(env, fontsize=9)
            ax.set_xticks(x, labels, rotation=40, ha="right", fontsize=7)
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
    """Per env, a radar of val satisfaction per template (I-IV), one polygon per label."""
    records = views.templates(rows)
    if not records:
        return _skip("templates", "no OOD-free val results with per-template rates")
    envs = _by_env(records)
    most = max(len(v) for v in envs.values())
    fig = Figure(figsize=(4.6 * len(envs), 4.2 + 0.14 * most))
    angles = np.linspace(0, 2 * np.pi, len(views.TEMPLATES), endpoint=False)
    for i, (env, recs) in enumerate(envs.items()):
        ax = fig.add_subplot(1, len(envs), i + 1, projection="polar")
        for r in recs:
            values = np.array([r[t] if r[t] is not None else np.nan for t in views.TEMPLATES])
            ax.plot(np.append(angles, angles[0]), np.append(values, values[0]), lw=1.2, label=r["label"])
        ax.set_xticks(angles, [ROMAN[t] for t in views.TEMPLATES], fontsize=7)
        ax.set_ylim(0, 1)
        ax.set_rlabel_position(112)
        ax.tick_params(axis="y", labelsize=6)
        ax.set_title(env, fontsize=9, pad=14)
        ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.08))
    _scale_title(fig, rows)
    fig.tight_layout()
    return Drawn("templates", save_figure(fig, out, "templates"), records=records)


def ode_steps(rows: list[dict], out: Path) -> Drawn:
    """Satisfaction against ODE steps (log x), val solid and train dashed, one colour per series;
    the paper's Dubins TeLoGraF points as crosses."""
    records = views.ode_steps(rows)
    if not records:
        return _skip("ode_steps", "no trained run evaluated at two or more ODE step counts")
    fig, panels = _env_panels(records)
    for ax, (env, recs) in panels:
        series: dict[str, list[dict]] = {}
        for r in recs:
            series.setdefault(r["series"], []).append(r)
        for k, (name, points) in enumerate(series.items()):
            color = f"C{k % 10}"
            steps = [p["ode_steps"] for p in points]
            for split, style in (("val", "-"), ("train", "--")):
                ys = [p[split] if p[split] is not None else np.nan for p in points]
                if not np.all(np.isnan(ys)):
                    ax.plot(steps, ys, style, marker="o", ms=3, color=color, label=f"{name} {split}")
        if env == ODE_STEPS["env"]:
            pts = sorted(ODE_STEPS["points"].items())
            ax.scatter([s for s, _ in pts], [v for _, (_, v) in pts], marker="x", color="black",
                       label=f"paper {ODE_STEPS['method']} val", zorder=3)
            ax.scatter([s for s, _ in pts], [t for _, (t, _) in pts], marker="+", color="black",
                       label=f"paper {ODE_STEPS['method']} train", zorder=3)
        ax.set_xscale("log")
        ax.set_ylim(0, 1.05)
        ax.set_xlabel("ODE steps")
        ax.set_ylabel("satisfaction")
        ax.set_title(env, fontsize=9)
        ax.legend(fontsize=6)
    _scale_title(fig, rows)
    fig.tight_layout()
    return Drawn("ode_steps", save_figure(fig, out, "ode_steps"), records=records)


def ood(rows: list[dict], out: Path) -> Drawn:
    """Val satisfaction against mean nodes per specification, one line per label (encoder),
    points annotated with the OOD k."""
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
            ax.plot([p["nodes_mean"] for p in points], [p["val"] for p in points], marker="o", ms=3, label=name)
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


FIGURES = {"main_comparison": main_comparison, "encoders": encoders, "templates": templates,
           "ode_steps": ode_steps, "ood": ood}  # the data figures; scenes reads its own files
