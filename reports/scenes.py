"""Example scenes: plan a few val specifications of one trained run and keep the best rollouts."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class Scene:
    spec: int  # index of the specification in its dataset
    template: str
    formula: object  # ablate.stl.Formula
    states: object  # (k, T + 1, n) tensor: the k best rollouts, best first
    x0: np.ndarray  # (n,) initial state
    best_rho: float


def pick_run(rows: list[dict]) -> Path | None:
    """The first trained run of the table whose folder still has ``checkpoints/last.ckpt``."""
    for r in rows:
        if r.get("encoder") and (Path(r["run_dir"]) / "checkpoints" / "last.ckpt").exists():
            return Path(r["run_dir"])
    return None


def plan_scenes(run: Path, n: int = 4, show: int = 4, samples: int | None = None,
                ode_steps: int | None = None, split: str = "val") -> tuple[object, list[Scene]]:
    """The run's env and the first ``n`` specifications of ``split`` in its dataset, each planned
    with ``samples`` samples and ``ode_steps`` steps (default: the run's eval settings), seed 0.
    Raises FileNotFoundError / ValueError when the run or its dataset cannot be loaded."""
    import torch

    from ablate.data.module import load_dataset
    from ablate.evaluate import eval_specs
    from ablate.fit import load_run
    from ablate.methods.learned import Learned, LearnedConfig
    from ablate.stl import parse, robustness
    from ablate.stl.templates import TEMPLATES

    cfg, planner, env = load_run(Path(run))
    if not cfg.data.get("path"):
        raise ValueError(f"{run}: config.yaml names no data.path")
    _, specs, demos = load_dataset(Path(cfg.data.path))
    items = eval_specs(specs, demos, split, n)
    if not items:
        raise ValueError(f"{cfg.data.path}: no {split} specification with a demonstration")
    config = LearnedConfig(samples=samples or cfg.eval.samples, ode_steps=ode_steps or cfg.eval.ode_steps)
    method = Learned(env, planner.eval(), config)
    scenes = []
    for item in items:
        formula = parse(item.formula)
        x0 = torch.as_tensor(item.x0, dtype=torch.float32, device=method.device)
        plans = method.plan(formula, x0, torch.Generator(device=method.device).manual_seed(0))
        with torch.no_grad():
            states = env.rollout(x0[None].expand(len(plans.controls), -1), plans.controls)
            rho = robustness(formula, env.positions(states))
        order = rho.argsort(descending=True)[:show]
        scenes.append(Scene(item.index, TEMPLATES[item.template], formula, states[order].cpu(),
                            np.asarray(item.x0), rho[order[0]].item()))
    return env, scenes
