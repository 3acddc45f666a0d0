"""The cross-entropy method over control sequences (Kapoor et al. 2020, as in TeLoGraF).

Each iteration draws ``population`` control sequences from a diagonal Gaussian (T, m), clamps
them to the control limits, scores their rollouts by exact robustness, and refits the Gaussian
to the ``elites`` best; the best sequence seen so far is carried into the next population, so
the best robustness never decreases."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from ablate.methods.base import Method, Plans, register
from ablate.stl import Formula, finite_or_lowest, robustness


@dataclass(frozen=True)
class CEMConfig:
    population: int = 64
    elites: int = 10
    iterations: int = 100
    init_std: float = 0.5  # initial std, as a fraction of the control limit
    min_std: float = 0.01  # floor on the std (as a fraction of the limit): keeps exploring
    smoothing: float = 0.0  # new = smoothing * old + (1 - smoothing) * elite statistics


@register
class CEM(Method):
    name = "cem"
    needs_dynamics = True
    Config = CEMConfig

    def __init__(self, env, config: CEMConfig | None = None) -> None:
        self.env, self.config = env, config or self.defaults(env)
        if not 0 < self.config.elites <= self.config.population:
            raise ValueError(f"cem: need 0 < elites <= population, got {self.config}")

    def plan(self, formula: Formula, x0: Tensor, generator: torch.Generator, also_keep=None) -> Plans:
        c, env = self.config, self.env
        limit = torch.tensor(env.control_limit)
        mean = torch.zeros(env.horizon, env.control_dim)
        std = c.init_std * limit.expand_as(mean).clone()
        x0s = x0.float()[None].expand(c.population, -1)
        best_u, best_rho = None, -float("inf")
        with torch.no_grad():
            for _ in range(c.iterations):
                u = env.clip_controls(mean + std * torch.randn((c.population, *mean.shape), generator=generator))
                if best_u is not None:
                    u[0] = best_u
                # NaN and +-inf rank lowest: a non-finite rollout is never an elite or the best
                rho = finite_or_lowest(robustness(formula, env.positions(env.rollout(x0s, u))))
                top = rho.topk(c.elites).indices
                if best_u is None or rho[top[0]] > best_rho:
                    best_u, best_rho = u[top[0]].clone(), rho[top[0]].item()
                elite = u[top]
                mean = c.smoothing * mean + (1 - c.smoothing) * elite.mean(0)
                std = c.smoothing * std + (1 - c.smoothing) * elite.std(0)
                std = torch.maximum(std, c.min_std * limit)
            u[0] = best_u
            return Plans(u, env.rollout(x0s, u))
