"""Dubins car (paper appendix A.1): state (x, y, theta, v), control (omega, a).

    x_{t+1} = x_t + v_t cos(theta_t) dt      theta_{t+1} = theta_t + omega_t dt
    y_{t+1} = y_t + v_t sin(theta_t) dt      v_{t+1}     = v_t + a_t dt
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch
from torch import Tensor

from envs.base import Env, register


@register
@dataclass(frozen=True)
class DubinsEnv(Env):
    name: ClassVar[str] = "dubins"
    state_dim: ClassVar[int] = 4
    control_dim: ClassVar[int] = 2
    start_speed: tuple[float, float] = (0.0, 1.0)

    def integrate(self, x0: Tensor, u: Tensor) -> Tensor:
        """Heading and speed are cumulative sums of the controls, and the position a
        cumulative sum of ``v cos(theta) dt``: no loop over time."""
        dt = self.dt
        zero = x0.new_zeros(x0.shape[0], 1)
        theta = x0[:, 2:3] + torch.cat([zero, torch.cumsum(u[..., 0] * dt, 1)], 1)  # (B, T+1)
        speed = x0[:, 3:4] + torch.cat([zero, torch.cumsum(u[..., 1] * dt, 1)], 1)
        vx, vy = speed[:, :-1] * torch.cos(theta[:, :-1]), speed[:, :-1] * torch.sin(theta[:, :-1])
        x = x0[:, 0:1] + torch.cat([zero, torch.cumsum(vx * dt, 1)], 1)
        y = x0[:, 1:2] + torch.cat([zero, torch.cumsum(vy * dt, 1)], 1)
        return torch.stack([x, y, theta, speed], dim=-1)

    def start_state(self, position: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        heading = rng.uniform(-math.pi, math.pi)
        speed = rng.uniform(*self.start_speed)
        return np.array([position[0], position[1], heading, speed], dtype=np.float64)
