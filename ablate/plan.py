"""``ablate plan "<STL>" run=DIR x0=[x,y]``: plan for a typed specification and draw it."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import torch

from ablate.stl import parse, robustness


@dataclass
class PlanConfig:
    run: str = ""  # a finished `ablate fit` run folder
    x0: list[float] = field(default_factory=list)  # initial state; position only is fine
    samples: int = 256
    ode_steps: int = 10
    show: int = 8  # best rollouts drawn
    seed: int = 0
    out: str = ""  # PNG path, default <run>/plan.png


def plan(text: str, config: PlanConfig) -> tuple[Path, float]:
    """Sample plans, roll them out, draw the best ``show``; returns the PNG and best robustness."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ablate.fit import load_run

    formula = parse(text)
    if not config.run:
        raise ValueError("ablate plan needs run=<run folder>")
    _, planner, env = load_run(Path(config.run))
    x0 = list(config.x0)
    if len(x0) not in (2, env.state_dim):
        full = f" or {env.state_dim} (the full state)" if env.state_dim != 2 else ""
        raise ValueError(f"x0 needs 2 numbers (x, y){full} for {env.name}, got {len(x0)}")
    x0 = torch.tensor(x0 + [0.0] * (env.state_dim - len(x0)), device=planner.device)
    enc = planner.encoder
    cond = enc.to_device(enc.collate([enc.featurize(formula)]))
    generator = torch.Generator(device=planner.device).manual_seed(config.seed)
    controls, _ = planner.sample(cond, x0, config.samples, config.ode_steps, generator=generator)
    with torch.no_grad():
        states = env.rollout(x0[None].expand(config.samples, -1), controls)
        rho = robustness(formula, env.positions(states))
    order = rho.argsort(descending=True)[: config.show]
    best = rho[order[0]].item()
    fig, ax = plt.subplots(figsize=(5, 5))
    env.draw(ax, formula, states[order].cpu(), x0=x0.cpu().numpy(),
             title=f"best robustness {best:.3f} ({'satisfied' if best > 0 else 'violated'})")
    out = Path(config.out) if config.out else Path(config.run) / "plan.png"
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out, best
