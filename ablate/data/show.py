"""``ablate data show``: a grid of scenes with their demonstrations, as a PNG."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import envs
from ablate.data.generate import DataConfig, dataset_dir
from ablate.data.shards import MANIFEST, DatasetError, dataset_shards, read_json
from ablate.stl import parse
from ablate.stl.templates import TEMPLATES


@dataclass
class ShowConfig:
    path: str = ""  # dataset folder; default: the built-in default dataset's
    n: int = 16  # scenes to draw
    out: str = ""  # PNG path, default <path>/show.png
    split: str = "train"  # train, val or all


def show(config: ShowConfig) -> Path:
    """Draw the first ``n`` solved specifications of the split; returns the PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    root = Path(config.path) if config.path else dataset_dir(DataConfig())
    if not (root / MANIFEST).exists():
        raise DatasetError(f"{root}: no {MANIFEST}; not a complete dataset folder")
    manifest = read_json(root / MANIFEST)
    env = envs.make(manifest["settings"]["env"])
    wanted = {"train": (0,), "val": (1,), "all": (0, 1)}.get(config.split)
    if wanted is None:
        raise ValueError(f"split must be train, val or all, got {config.split!r}")
    scenes = []
    for shard in dataset_shards(root, manifest):
        for j, index in enumerate(shard.specs["spec_index"]):
            if shard.specs["split"][j] not in wanted or shard.specs["n_demos"][j] == 0:
                continue
            rows = shard.demos["spec_index"] == index
            scenes.append((index, shard.specs["formula"][j], shard.specs["template"][j],
                           shard.demos["states"][rows]))
            if len(scenes) == config.n:
                break
        if len(scenes) == config.n:
            break
    cols = math.ceil(math.sqrt(len(scenes))) or 1
    rows_n = math.ceil(len(scenes) / cols) or 1
    fig, axes = plt.subplots(rows_n, cols, figsize=(2.6 * cols, 2.6 * rows_n), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, (index, text, template, states) in zip(axes.flat, scenes):
        ax.axis("on")
        env.draw(ax, parse(text), states,
                 title=f"#{index} {TEMPLATES[template]}, {len(states)} demos")
    fig.tight_layout()
    out = Path(config.out) if config.out else root / "show.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
