"""What every figure module shares: :class:`Drawn`, the rate bars with their intervals and n,
panels per env, the scale in the title, saving (``reports.io.save_figure``, looked up at call
time so a test can watch it)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from reports import io, views

PAPER = "tab:red"  # the paper's numbers
ROMAN = {"single": "I single", "multi": "II multi", "sequential": "III sequential", "partial": "IV partial"}


@dataclass
class Drawn:
    name: str
    paths: list[Path] | None  # [pdf, png], None when skipped
    reason: str = ""  # why it was skipped
    records: list = field(default_factory=list)  # the data drawn
    scale: str | None = None  # the scale of the runs drawn (None: not chosen, e.g. classical methods only)


def save(fig: Figure, out: Path, name: str) -> list[Path]:
    return io.save_figure(fig, out, name)


def n_label(r: dict, name: str) -> str | None:
    """``n=256`` (a single run) or ``n=256x2`` (specifications x repeats), None without counts."""
    shape, trials = r.get(f"{name}_shape"), r.get(f"{name}_n")
    if shape and shape[1] > 1:
        return f"n={shape[0]}x{shape[1]}"
    return f"n={trials}" if trials else None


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


def _rate_bars(ax, x, recs: list[dict], name: str, width: float, color, label: str | None = None,
               rotate: bool = False, hatch: str | None = None) -> None:
    """Bars of a rate with their intervals as error bars and ``n=N`` above each."""
    values = np.array([r[name] if r.get(name) is not None else np.nan for r in recs])
    ax.bar(x, values, width, yerr=_yerr(recs, name), color=color, label=label, hatch=hatch, edgecolor="white",
           error_kw={"elinewidth": 1.0, "capsize": 3, "capthick": 1.0, "ecolor": "0.2"})
    for xi, r, v in zip(x, recs, values):
        text = n_label(r, name)
        if text and not np.isnan(v):
            top = r[f"{name}_ci"][1] if r.get(f"{name}_ci") else v
            ax.text(xi, top + 0.02, text, ha="center", va="bottom", fontsize=6.5, rotation=90 if rotate else 0)
    ax.set_ylim(0, 1.25 if rotate else 1.14)
    ax.set_yticks(np.linspace(0, 1, 6))


def _scale_title(fig: Figure, rows: list[dict]) -> None:
    """The scale(s) of the rows drawn and the specifications they score, as the figure's title."""
    present = views.scales(rows)
    parts = [f"scale={', '.join(present)}" + ("" if len(present) == 1 else " (mixed!)")] if present else []
    sets = sorted({views.spec_set(r) for r in rows})
    if len(sets) == 1:
        parts.append(views.SPEC_SETS[sets[0]])
    elif sets:
        parts.append("every specification beside the solved-only ones")
    if parts:
        fig.suptitle("; ".join(parts), fontsize=8)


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
    return Drawn(name, save(fig, out, name), records=records)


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
