"""``ablate plan "<STL>" run=DIR x0=[x,y]``: plan for a typed specification and draw it."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import torch

from ablate.precision import sampling_dtype
from ablate.stl import parse, robustness


@dataclass
class PlanConfig:
    run: str = ""  # a finished `ablate fit` run folder
    x0: list[float] = field(default_factory=list)  # initial state; position only is fine
    samples: int = 256
    ode_steps: int = 10
    precision: str = "auto"  # sampling: auto | bf16 | fp32
    show: int = 8  # best rollouts drawn
    seed: int = 0
    out: str = ""  # PNG path, default <run>/plan.png


def plan(text: str, config: PlanConfig) -> tuple[Path, float, str]:
    """Sample plans, roll them out, draw the best ``show``; returns the PNG, the best
    robustness and what it is of.

    Simulated envs (mazes): plans are ranked by their predicted states, the best is executed
    in the simulator and drawn as executed; the robustness returned is the executed one's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ablate.fit import load_run

    formula = parse(text)
    if not config.run:
        raise ValueError("ablate plan needs run=<run folder>")
    _, planner, env = load_run(Path(config.run))
    x0 = list(config.x0)
    planar = env.scene.dim == 2  # the state starts with the (x, y) the predicates read
    if len(x0) != env.state_dim and not (planar and len(x0) == 2):
        choices = [f"{env.state_dim} numbers (the full state)"]
        if planar:
            choices = ["2 numbers (x, y)"] + (choices if env.state_dim != 2 else [])
        raise ValueError(f"x0 needs {' or '.join(choices)} for {env.name}, got {len(x0)}")
    x0 = torch.tensor(x0 + [0.0] * (env.state_dim - len(x0)), device=planner.device)
    enc = planner.encoder
    cond = enc.to_device(enc.collate([enc.featurize(formula)]))
    generator = torch.Generator(device=planner.device).manual_seed(config.seed)
    dtype = sampling_dtype(config.precision, planner.device)
    controls, predicted = planner.sample(cond, x0, config.samples, config.ode_steps, generator=generator, dtype=dtype)
    with torch.no_grad():
        if env.simulated:  # rank by the plans themselves, then run the best in the simulator
            states = predicted
        else:
            states = env.rollout(x0[None].expand(config.samples, -1), controls)
        rho = robustness(formula, env.positions(states))
    order = rho.argsort(descending=True)[: config.show]
    best, what = rho[order[0]].item(), "best robustness"
    if env.simulated:  # the best plan as executed, drawn in place of its plan
        executed = env.execute(x0, predicted[order[0]], controls[order[0]])
        best, what = robustness(formula, env.positions(executed[None])).item(), "executed robustness"
        states = torch.cat([executed[None], states[order[1:]]])
        order = torch.arange(len(states))
    fig, ax = plt.subplots(figsize=(5, 5))
    env.draw(ax, formula, states[order].cpu(), x0=x0.cpu().numpy(),
             title=f"{what} {best:.3f} ({'satisfied' if best > 0 else 'violated'})")
    out = Path(config.out) if config.out else Path(config.run) / "plan.png"
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out, best, what
