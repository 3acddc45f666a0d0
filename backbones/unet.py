"""Temporal U-Net (Janner et al. 2022, "diffuser"): the denoiser / velocity network of both backbones.

Trajectories are rows: x: (B, T, C) in and out; convolutions run over time on (B, C, T). A
sinusoidal embedding of the time t: (B,) in [0, 1] goes through an MLP (Mish); the condition
cond: (B, D) goes through its own MLP and is added to it. Each residual block (Conv1d k=5 +
GroupNorm(8) + Mish, twice) adds a projection of that embedding after its first conv. Widths
``dim * mults`` per level, T halved between levels (so T must be divisible by 2^(levels - 1) = 8),
a middle block at the lowest resolution, then back up with skip connections from every level.
With ``attention`` (the reference's, :mod:`backbones.attention`), a residual, pre-norm linear
attention follows the two blocks of every level, down and up, and sits between the two middle
blocks.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from backbones.attention import ResidualAttention
from backbones.conv import Conv1d
from backbones.mish import FusedMish

GROUPS = 8  # GroupNorm groups: every width dim x mult must be a multiple of them


def sinusoidal(t: Tensor, dim: int, scale: float = 1000.0) -> Tensor:
    """t: (B,) in [0, 1] -> (B, dim): sin and cos of ``scale * t`` at geometric frequencies."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device) / max(half - 1, 1))
    angles = scale * t.float()[:, None] * freqs
    return torch.cat([angles.sin(), angles.cos()], dim=-1)


class ConvBlock(nn.Sequential):
    """Conv1d(kernel 5, same length) -> GroupNorm(8) -> Mish: (B, cin, T) -> (B, cout, T)."""

    def __init__(self, cin: int, cout: int, kernel: int = 5) -> None:
        super().__init__(Conv1d(cin, cout, kernel, padding=kernel // 2), nn.GroupNorm(GROUPS, cout), FusedMish())


class ResBlock(nn.Module):
    """Two conv blocks, the embedding e: (B, E) projected and added after the first, plus a
    (1x1 conv) shortcut: x: (B, cin, T) -> (B, cout, T)."""

    def __init__(self, cin: int, cout: int, emb: int) -> None:
        super().__init__()
        self.first, self.second = ConvBlock(cin, cout), ConvBlock(cout, cout)
        self.emb = nn.Sequential(FusedMish(), nn.Linear(emb, cout))
        self.shortcut = Conv1d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x: Tensor, e: Tensor) -> Tensor:
        h = self.first(x) + self.emb(e)[:, :, None]
        return self.second(h) + self.shortcut(x)


class TemporalUNet(nn.Module):
    """eps / velocity network: x: (B, T, C), t: (B,) in [0, 1], cond: (B, cond_dim) -> (B, T, C)."""

    def __init__(
        self, channels: int = 4, cond_dim: int = 288, dim: int = 32, mults: tuple[int, ...] = (1, 2, 4, 8),
        attention: bool = False,
    ) -> None:
        super().__init__()
        widths = [dim * m for m in mults]
        emb = 4 * dim
        self.dim, self.factor = dim, 2 ** (len(widths) - 1)
        self.time = nn.Sequential(nn.Linear(dim, emb), FusedMish(), nn.Linear(emb, emb))
        self.cond = nn.Sequential(nn.Linear(cond_dim, emb), FusedMish(), nn.Linear(emb, emb))

        def attend(width: int) -> nn.Module:
            return ResidualAttention(width) if attention else nn.Identity()

        self.down, self.pool, self.down_attn = nn.ModuleList(), nn.ModuleList(), nn.ModuleList()
        cin = channels
        for i, w in enumerate(widths):
            self.down.append(nn.ModuleList([ResBlock(cin, w, emb), ResBlock(w, w, emb)]))
            self.down_attn.append(attend(w))
            last = i == len(widths) - 1
            self.pool.append(nn.Identity() if last else nn.Conv1d(w, w, 3, stride=2, padding=1))
            cin = w
        self.mid = nn.ModuleList([ResBlock(cin, cin, emb), ResBlock(cin, cin, emb)])
        self.mid_attn = attend(cin)
        self.up, self.unpool, self.up_attn = nn.ModuleList(), nn.ModuleList(), nn.ModuleList()
        for i in reversed(range(len(widths))):
            w, out = widths[i], widths[max(i - 1, 0)]
            self.up.append(nn.ModuleList([ResBlock(2 * w, out, emb), ResBlock(out, out, emb)]))
            self.up_attn.append(attend(out))
            up = nn.ConvTranspose1d(out, out, 4, stride=2, padding=1) if i > 0 else nn.Identity()
            self.unpool.append(up)
        self.out = nn.Sequential(ConvBlock(widths[0], widths[0]), Conv1d(widths[0], channels, 1))

    def check_horizon(self, horizon: int) -> None:
        """Raise ValueError unless the horizon survives the downsampling (divisible by 8)."""
        if horizon % self.factor:
            raise ValueError(f"TemporalUNet needs a horizon divisible by {self.factor}, got T = {horizon}")

    def forward(self, x: Tensor, t: Tensor, cond: Tensor) -> Tensor:
        """x: (B, T, C), t: (B,) in [0, 1], cond: (B, cond_dim) -> (B, T, C)."""
        self.check_horizon(x.shape[1])
        e = self.time(sinusoidal(t.expand(x.shape[0]), self.dim)) + self.cond(cond)
        h, skips = x.transpose(1, 2), []
        for (a, b), attn, pool in zip(self.down, self.down_attn, self.pool):
            h = attn(b(a(h, e), e))
            skips.append(h)
            h = pool(h)
        first, second = self.mid
        h = second(self.mid_attn(first(h, e)), e)
        for (a, b), attn, unpool in zip(self.up, self.up_attn, self.unpool):
            h = unpool(attn(b(a(torch.cat([h, skips.pop()], dim=1), e), e)))
        return self.out(h).transpose(1, 2)
