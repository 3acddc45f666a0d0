"""``ablate data show``: a grid of scenes with their demonstrations, as a PNG.

Each scene is titled with its index, template, demonstrations and its formula (wrapped, in a
small font), its axes span the env's workspace (ticks at the bounds); one legend names what
the scenes show (start, goals, obstacles, walls, keys, doors, demonstrations)."""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import envs
from ablate.data.generate import DataConfig, dataset_dir
from ablate.data.shards import MANIFEST, DatasetError, dataset_shards, read_json
from ablate.stl import parse
from ablate.stl.polarity import atom_polarity
from ablate.stl.templates import TEMPLATES

WRAP = 48  # characters per title line of a formula
LINES = 8  # title lines of a formula at most (the rest cut, "...")
# what the envs' ``draw`` colours mean (envs.base: goals, obstacles; the mazes: walls, keys, doors)
PATCHES = [("tab:green", "goals"), ("tab:red", "obstacles"), ("0.55", "walls"), ("gold", "keys"),
           ("tab:purple", "doors")]


@dataclass
class ShowConfig:
    path: str = ""  # dataset folder; default: the built-in default dataset's
    n: int = 16  # scenes to draw
    out: str = ""  # PNG path, default <path>/show.png
    split: str = "train"  # train, val or all


@dataclass
class Scene:
    index: int
    formula: str
    template: str
    states: np.ndarray  # (k, T + 1, n): its demonstrations


def read_scenes(config: ShowConfig) -> tuple[Path, object, list[Scene]]:
    """(dataset folder, env, the first ``n`` solved specifications of the split)."""
    root = Path(config.path) if config.path else dataset_dir(DataConfig())
    if not (root / MANIFEST).exists():
        raise DatasetError(f"{root}: no {MANIFEST}; not a complete dataset folder")
    manifest = read_json(root / MANIFEST)
    env = envs.make(manifest["settings"]["env"])
    wanted = {"train": (0,), "val": (1,), "all": (0, 1)}.get(config.split)
    if wanted is None:
        raise ValueError(f"split must be train, val or all, got {config.split!r}")
    scenes: list[Scene] = []
    for shard in dataset_shards(root, manifest):
        for j, index in enumerate(shard.specs["spec_index"]):
            if shard.specs["split"][j] not in wanted or shard.specs["n_demos"][j] == 0:
                continue
            rows = shard.demos["spec_index"] == index
            scenes.append(Scene(int(index), str(shard.specs["formula"][j]), TEMPLATES[shard.specs["template"][j]],
                                shard.demos["states"][rows]))
            if len(scenes) == config.n:
                return root, env, scenes
    return root, env, scenes


def title(scene: Scene) -> str:
    """``#index template, k demos`` over the formula, wrapped at :data:`WRAP` characters."""
    lines = textwrap.wrap(scene.formula, WRAP, break_on_hyphens=False) or [""]
    if len(lines) > LINES:
        lines = [*lines[:LINES - 1], lines[LINES - 1][:WRAP - 4] + " ..."]
    demos = f"{len(scene.states)} demo" + ("" if len(scene.states) == 1 else "s")
    return "\n".join([f"#{scene.index} {scene.template}, {demos}", *lines])


def legend_handles(axes, formulas) -> list:
    """Proxy artists for what the axes show, in a fixed order: start, each patch colour of
    :data:`PATCHES` drawn (goals and obstacles of rendered scenes, which have no patches, from
    the formulas), demonstrations."""
    from matplotlib.colors import to_rgb
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    drawn = {tuple(np.round(to_rgb(p.get_facecolor()), 3)) for ax in axes for p in ax.patches}
    if any(ax.images for ax in axes):  # a rendering (Panda): goals green, obstacles red
        for formula in formulas:
            for negative_only in atom_polarity(formula).values():
                drawn.add(tuple(np.round(to_rgb("tab:red" if negative_only else "tab:green"), 3)))
    handles = [Line2D([], [], color="0.3", marker="o", ls="none", ms=4, label="start")]
    handles += [Patch(color=color, alpha=0.45, label=name) for color, name in PATCHES
                if tuple(np.round(to_rgb(color), 3)) in drawn]
    if any(ax.lines for ax in axes):
        handles.append(Line2D([], [], color="tab:blue", lw=1.2, label="demonstrations"))
    return handles


def figure(env, scenes: list[Scene]):
    """The grid of scenes as a matplotlib ``Figure`` and the legend's labels."""
    from matplotlib.figure import Figure

    cols = math.ceil(math.sqrt(len(scenes))) or 1
    rows_n = math.ceil(len(scenes) / cols) or 1
    lines = max((title(s).count("\n") + 1 for s in scenes), default=1)
    # inches: a square axes per cell, its title's lines above it, the bounds' ticks around it
    side, left, below, above = 2.25, 0.3, 0.28, 0.105 * lines + 0.3
    width, height, foot = side + left + 0.15, side + below + above, 0.35
    fig = Figure(figsize=(width * cols, height * rows_n + foot))
    W, H = fig.get_size_inches()
    axes = []
    for k in range(rows_n * cols):
        r, c = divmod(k, cols)
        axes.append(fig.add_axes(((c * width + left) / W, (foot + (rows_n - 1 - r) * height + below) / H,
                                  side / W, side / H)))
        axes[-1].axis("off")
    formulas = []
    for ax, scene in zip(axes, scenes):
        ax.axis("on")
        formula = parse(scene.formula)
        formulas.append(formula)
        env.draw(ax, formula, scene.states)
        ax.set_title(title(scene), fontsize=5.5, loc="left")
    handles = legend_handles(axes[:len(scenes)], formulas)
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=7, frameon=False)
    return fig, [h.get_label() for h in handles]


def show(config: ShowConfig) -> Path:
    """Draw the first ``n`` solved specifications of the split; returns the PNG path."""
    root, env, scenes = read_scenes(config)
    fig, _ = figure(env, scenes)
    out = Path(config.out) if config.out else root / "show.png"
    fig.savefig(out, dpi=110)
    return out
