"""Conditional flow matching on the linear path (Lipman et al. 2023; TeLoGraF's flow backbone).

Noise X0 ~ N(0, I) at t = 0, data X1 at t = 1, ``X_t = t X1 + (1 - t) X0``; the network regresses
the path's velocity ``X1 - X0``. Training times lie on the sampler's grid ``t = k / N_s``,
k ~ U{0 .. N_s - 1}; sampling integrates ``dx/dt = v(x, t, cond) [+ guide(x, step)]`` from t = 0
to t = 1 by Euler steps of size 1 / steps (step i of N at t = i / N).
"""

from __future__ import annotations

from typing import ClassVar

import torch
from torch import Tensor

from ablate.precision import full_precision
from backbones import Backbone, Guide, SamplerStep, register
from backbones.networks import call_network, make_network


@register
class FlowMatching(Backbone):
    """Flow matching backbone over trajectories (B, T, C) given a condition (B, cond_dim)."""

    name: ClassVar[str] = "flow"

    def __init__(
        self, channels: int = 4, horizon: int = 64, cond_dim: int = 288, dim: int = 32, train_steps: int = 100,
        net: str = "unet", attention: bool = False,
    ) -> None:
        super().__init__()
        self.channels, self.horizon, self.train_steps = channels, horizon, train_steps
        self.net = make_network(net, channels, horizon, cond_dim, dim, attention)

    def velocity(self, x: Tensor, t: Tensor, cond: Tensor) -> Tensor:
        """x: (B, T, C), t: (B,) in [0, 1], cond: (B, cond_dim) -> velocity (B, T, C)."""
        return call_network(self, x, t, cond)

    def loss(self, x1: Tensor, cond: Tensor) -> Tensor:
        """MSE between v(X_t, t) and X1 - X0 (channels weighted where set); x1: (B, T, C),
        cond: (B, cond_dim).

        Random draws, in this order: x0 = randn_like(x1), then k = randint(0, N_s, (B,))."""
        x0 = torch.randn_like(x1)
        k = torch.randint(0, self.train_steps, (x1.shape[0],), device=x1.device)
        t = k.to(x1.dtype) / self.train_steps
        tb = t[:, None, None]
        xt = tb * x1 + (1 - tb) * x0
        return self.mse(self.velocity(xt, t, cond), x1 - x0)

    @torch.no_grad()
    def sample(
        self, cond: Tensor, steps: int = 100, guide: Guide | None = None,
        generator: torch.Generator | None = None,
    ) -> Tensor:
        """Euler integration from noise (t = 0) to data (t = 1): cond: (B, cond_dim) -> (B, T, C).

        The start noise is ``randn((B, T, C), generator=generator)``; ``guide(x, step)`` (B, T, C),
        called with gradients enabled at Euler step ``i`` of ``steps`` (``SamplerStep(i, steps,
        t)``, t = i / steps), is added to the velocity at every step."""
        if steps < 1:
            raise ValueError(f"need at least one Euler step, got {steps}")
        B = cond.shape[0]
        shape = (B, self.horizon, self.channels)
        x = torch.randn(shape, generator=generator, device=cond.device, dtype=cond.dtype)
        for i in range(steps):
            t = torch.full((B,), i / steps, device=cond.device)
            v = self.velocity(x, t, cond)
            if guide is not None:
                with torch.enable_grad(), full_precision(x.device):
                    v = v + guide(x.detach(), SamplerStep(i, steps, t)).detach()
            x = x + v / steps
        return x
