"""Grad and Grad-lite (Dawson & Fan 2022, as in TeLoGraF): gradient descent on smooth
robustness through the dynamics at test time, 64 initialisations, the demonstration solver's
loss and optimiser (:func:`ablate.solver.optimize`); 50 iterations (Grad) or 10 (Grad-lite).

The plans are the optimised controls beside the initial ones (128 candidates), so the best
robustness is never below the starting point's, whatever the smooth loss did.

``stop_rho`` (off by default, as in the paper): stop as soon as the best of its rollouts
has exact robustness >= stop_rho, checked every ``check_every`` iterations
(:func:`ablate.solver.optimize`'s early stop). It is the same rule as refinement's
``refine_stop_rho``, so the two can be compared on equal terms."""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch
from torch import Tensor

from ablate.methods.base import Method, Plans, register
from ablate.solver import SolverConfig, optimize_counted, stop_at
from ablate.stl import Formula


@dataclass(frozen=True)
class GradConfig:
    inits: int = 64
    iterations: int = 50
    lr: float = 0.1
    tau: float = 20.0
    margin: float = 0.5
    control_cost: float = 0.01
    init_scale: float = 0.1  # std of the initial tanh pre-activations
    stop_rho: float | None = None  # early stop at this exact robustness (None: all iterations)
    check_every: int = 5


@register
class Grad(Method):
    name = "grad"
    needs_dynamics = True
    Config = GradConfig

    def __init__(self, env, config: GradConfig | None = None) -> None:
        self.env, self.config = env, config or self.defaults(env)

    def plan(self, formula: Formula, x0: Tensor, generator: torch.Generator, also_keep=None) -> Plans:
        c, env = self.config, self.env
        solver = SolverConfig(starts=1, inits=c.inits, iterations=c.iterations, lr=c.lr, tau=c.tau,
                              margin=c.margin, control_cost=c.control_cost, **stop_at(c.stop_rho, c.check_every))
        z0 = c.init_scale * torch.randn((1, c.inits, env.horizon, env.control_dim), generator=generator)
        x0_all = x0.float()[None, None].expand(1, c.inits, -1)
        final, steps = optimize_counted(env, [formula], x0_all, z0, solver)
        with torch.no_grad():
            controls = env.squash(torch.cat([final[0], z0[0]]))
            states = env.rollout(x0.float()[None].expand(len(controls), -1), controls)
            return Plans(controls, states, solver_iterations=int(steps[0]))


@register
class GradLite(Grad):
    name = "grad_lite"

    @classmethod
    def base_defaults(cls) -> GradConfig:
        return replace(GradConfig(), iterations=10)
