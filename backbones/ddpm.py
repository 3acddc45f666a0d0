"""DDPM (Ho et al. 2020) with the cosine schedule of Nichol & Dhariwal (2021), epsilon prediction.

Steps k = 0 .. K-1 (K = ``steps``), ``abar_k = prod_{j <= k} (1 - beta_j)`` and
``x_k = sqrt(abar_k) x + sqrt(1 - abar_k) eps``; the network sees the normalised step k / K.
Sampling is ancestral: from x_{K-1} ~ N(0, I), predict x0 from eps (clipped to [-clip, clip]:
data are standardised, not in [-1, 1]), step to the posterior mean with the posterior variance
beta_tilde. Fewer sampling steps use evenly strided timesteps with the respaced schedule
``beta'_i = 1 - abar_{tau_i} / abar_{tau_{i-1}}`` (still ancestral, not DDIM).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
import torch
from torch import Tensor

from ablate.precision import full_precision
from backbones import Backbone, Guide, SamplerStep, register
from backbones.networks import call_network, make_network


def cosine_alpha_bar(steps: int, s: float = 0.008, max_beta: float = 0.999) -> np.ndarray:
    """abar_k for k = 0 .. steps-1 (float64): betas from ``f(k) = cos^2(((k / K) + s) / (1 + s) pi/2)``
    as ``1 - f(k + 1) / f(k)``, clipped to ``<= max_beta``, then ``abar = cumprod(1 - beta)``."""
    f = np.cos((np.arange(steps + 1) / steps + s) / (1 + s) * math.pi / 2) ** 2
    betas = np.minimum(1 - f[1:] / f[:-1], max_beta)
    return np.cumprod(1 - betas)


@register
class DDPM(Backbone):
    """Denoising diffusion backbone over trajectories (B, T, C) given a condition (B, cond_dim)."""

    name: ClassVar[str] = "ddpm"

    def __init__(
        self, channels: int = 4, horizon: int = 64, cond_dim: int = 288, dim: int = 32,
        steps: int = 100, clip: float = 5.0, net: str = "unet", attention: bool = False,
    ) -> None:
        super().__init__()
        self.channels, self.horizon, self.steps, self.clip = channels, horizon, steps, clip
        self.net = make_network(net, channels, horizon, cond_dim, dim, attention)
        self.register_buffer("alpha_bar", torch.tensor(cosine_alpha_bar(steps), dtype=torch.float32))

    def epsilon(self, x: Tensor, k: Tensor, cond: Tensor) -> Tensor:
        """Predicted noise: x: (B, T, C) at integer steps k: (B,), cond: (B, cond_dim) -> (B, T, C)."""
        return call_network(self, x, k.float() / self.steps, cond)

    def loss(self, x1: Tensor, cond: Tensor) -> Tensor:
        """MSE on eps (channels weighted where set); x1: (B, T, C) clean data, cond: (B, cond_dim).

        Random draws, in this order: eps = randn_like(x1), then k = randint(0, K, (B,))."""
        eps = torch.randn_like(x1)
        k = torch.randint(0, self.steps, (x1.shape[0],), device=x1.device)
        ab = self.alpha_bar[k][:, None, None]
        xk = ab.sqrt() * x1 + (1 - ab).sqrt() * eps
        return self.mse(self.epsilon(xk, k, cond), eps)

    def timesteps(self, steps: int) -> list[int]:
        """``steps`` evenly strided training steps, descending from K-1 (ending at 0 when steps > 1)."""
        if not 1 <= steps <= self.steps:
            raise ValueError(f"DDPM samples with 1 .. {self.steps} steps, got {steps}")
        return sorted({round(v) for v in np.linspace(self.steps - 1, 0, steps)}, reverse=True)

    @torch.no_grad()
    def sample(
        self, cond: Tensor, steps: int | None = None, guide: Guide | None = None,
        generator: torch.Generator | None = None,
    ) -> Tensor:
        """Ancestral sampling: cond: (B, cond_dim) -> (B, T, C); ``steps`` defaults to K.

        Noise comes from ``randn(..., generator=generator)``: the start, then one draw per step
        but the last. ``guide(x, step)`` (B, T, C), called with gradients enabled at the i-th
        (0-based) of the N sampling steps, training step k (``SamplerStep(i, N, k / K)``), is
        added to the posterior mean scaled by the posterior variance (diffuser's guided sampling)."""
        B, dev = cond.shape[0], cond.device
        shape = (B, self.horizon, self.channels)
        x = torch.randn(shape, generator=generator, device=dev, dtype=cond.dtype)
        taus = self.timesteps(self.steps if steps is None else steps)
        for i, k in enumerate(taus):
            ab = self.alpha_bar[k]
            ab_prev = self.alpha_bar[taus[i + 1]] if i + 1 < len(taus) else torch.ones_like(ab)
            beta = 1 - ab / ab_prev
            kk = torch.full((B,), k, device=dev, dtype=torch.long)
            eps = self.epsilon(x, kk, cond)
            x0 = ((x - (1 - ab).sqrt() * eps) / ab.sqrt()).clamp(-self.clip, self.clip)
            mean = (ab_prev.sqrt() * beta * x0 + (1 - beta).sqrt() * (1 - ab_prev) * x) / (1 - ab)
            var = beta * (1 - ab_prev) / (1 - ab)
            if guide is not None:
                with torch.enable_grad(), full_precision(x.device):
                    step = SamplerStep(i, len(taus), kk.float() / self.steps)
                    mean = mean + var * guide(x.detach(), step).detach()
            x = mean
            if i + 1 < len(taus):
                x = x + var.sqrt() * torch.randn(shape, generator=generator, device=dev, dtype=cond.dtype)
        return x
