"""CTG (Zhong et al. 2023, as adapted in TeLoGraF appendix C.3): a goal-conditioned flow model
whose samples are guided, in the last ``guide_steps`` Euler steps, by gradient steps on
``relu(margin - rho)``, rho being the smooth robustness of the rollout of the sample's controls
through the env's dynamics. Train it with ``encoder=goal`` (objects, no STL structure)."""

from __future__ import annotations

from typing import ClassVar

import torch
from torch import Tensor

from ablate.stl import Formula, robustness
from backbones import register
from backbones.flow import FlowMatching
from backbones.guidance import gradient_guide


@register
class CTG(FlowMatching):
    """Flow matching (trained exactly like ``flow``) with robustness guidance at sampling."""

    name: ClassVar[str] = "ctg"
    guided: ClassVar[bool] = True

    def __init__(self, channels: int = 4, horizon: int = 64, cond_dim: int = 288, dim: int = 32,
                 train_steps: int = 100, guide_steps: int = 10, guide_iters: int = 3, guide_lr: float = 0.1,
                 guide_scale: float = 1.0, margin: float = 0.5, tau: float = 20.0, net: str = "unet",
                 attention: bool = False) -> None:
        super().__init__(channels, horizon, cond_dim, dim, train_steps, net, attention)
        self.guide_steps, self.guide_iters, self.guide_lr = guide_steps, guide_iters, guide_lr
        self.guide_scale, self.margin, self.tau = guide_scale, margin, tau

    def guide(self, formula: Formula, env, x0: Tensor, planner, steps: int):
        """The guide for one formula and initial state x0 (n,), world units (whatever
        ``steps``: the sampler tells each call which of its steps it is)."""

        def cost(rows: Tensor) -> Tensor:  # (B, T, C) standardised -> (B,)
            controls, _ = planner.decode(rows, x0)
            states = env.rollout(x0[None].expand(len(rows), -1), controls)
            rho = robustness(formula, env.positions(states), tau=self.tau)
            return torch.relu(self.margin - rho)

        return gradient_guide(cost, self.guide_steps, self.guide_iters, self.guide_lr, self.guide_scale)
