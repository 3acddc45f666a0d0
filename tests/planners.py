"""A tiny untrained planner on the shared tiny dataset, for tests of sampling and methods."""

from __future__ import annotations

from ablate.config import compose
from ablate.data.shards import load_dataset
from ablate.fit import build_planner

SMALL = ["encoder.hidden=16", "encoder.out_dim=16", "model.dim=8", "model.x0_dim=8"]


def tiny_planner(tiny_data, backbone: str, *extra: str):
    """(planner in eval mode, env) of ``backbone`` at the SMALL sizes, stats of ``tiny_data``."""
    cfg = compose([f"backbone={backbone}", *SMALL, *extra])
    manifest, _, _ = load_dataset(tiny_data)
    planner, env = build_planner(cfg, manifest["stats"])
    return planner.eval(), env
