"""Single integrator: state (x, y), control (u, v), ``p_{t+1} = p_t + u_t dt``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch
from torch import Tensor

from envs.base import Env, register


@register
@dataclass(frozen=True)
class LinearEnv(Env):
    name: ClassVar[str] = "linear"
    state_dim: ClassVar[int] = 2
    control_dim: ClassVar[int] = 2

    def integrate(self, x0: Tensor, u: Tensor) -> Tensor:
        """Closed form, no loop over time: x_t = x_0 + dt * sum_{s<t} u_s."""
        steps = torch.cumsum(u * self.dt, dim=1)
        return torch.cat([x0[:, None], x0[:, None] + steps], dim=1)
