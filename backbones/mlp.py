"""Trajectory MLP: a light alternative to the temporal U-Net as a backbone's network.

The whole trajectory x: (B, T, C) is flattened to (B, T*C) and passed through residual blocks
(LayerNorm -> Linear -> + embedding -> Mish -> Linear) of width ``16 * dim``; the time and the
condition are embedded as in the U-Net and added inside every block. A handful of matrix
products per call instead of the U-Net's ~50 convolutions: on a CPU a call at small batches
costs a fraction of a millisecond, which is what a sampler followed by refinement needs
(README, "Baselines and the comparison").
"""

from __future__ import annotations

from torch import Tensor, nn

from backbones.mish import FusedMish
from backbones.unet import sinusoidal


class Block(nn.Module):
    """h + Linear(Mish(Linear(LayerNorm(h)) + proj(e))): (B, H), e: (B, E) -> (B, H)."""

    def __init__(self, hidden: int, emb: int) -> None:
        super().__init__()
        self.norm, self.inner, self.outer = nn.LayerNorm(hidden), nn.Linear(hidden, hidden), nn.Linear(hidden, hidden)
        self.emb, self.act = nn.Linear(emb, hidden), FusedMish()

    def forward(self, h: Tensor, e: Tensor) -> Tensor:
        return h + self.outer(self.act(self.inner(self.norm(h)) + self.emb(e)))


class TrajectoryMLP(nn.Module):
    """eps / velocity network: x: (B, T, C), t: (B,) in [0, 1], cond: (B, cond_dim) -> (B, T, C)."""

    def __init__(self, channels: int = 4, horizon: int = 64, cond_dim: int = 288, dim: int = 32,
                 blocks: int = 3) -> None:
        super().__init__()
        hidden, emb = 16 * dim, 4 * dim
        self.dim, self.shape = dim, (horizon, channels)
        self.time = nn.Sequential(nn.Linear(dim, emb), FusedMish(), nn.Linear(emb, emb))
        self.cond = nn.Sequential(nn.Linear(cond_dim, emb), FusedMish(), nn.Linear(emb, emb))
        self.inp = nn.Linear(horizon * channels, hidden)
        self.blocks = nn.ModuleList(Block(hidden, emb) for _ in range(blocks))
        self.out = nn.Sequential(nn.LayerNorm(hidden), FusedMish(), nn.Linear(hidden, horizon * channels))

    def check_horizon(self, horizon: int) -> None:
        """Raise ValueError unless trajectories have the horizon this network was built for."""
        if horizon != self.shape[0]:
            raise ValueError(f"TrajectoryMLP was built for horizon {self.shape[0]}, got T = {horizon}")

    def forward(self, x: Tensor, t: Tensor, cond: Tensor) -> Tensor:
        """x: (B, T, C), t: (B,) in [0, 1], cond: (B, cond_dim) -> (B, T, C)."""
        self.check_horizon(x.shape[1])
        e = self.time(sinusoidal(t.expand(x.shape[0]), self.dim)) + self.cond(cond)
        h = self.inp(x.flatten(1))
        for block in self.blocks:
            h = block(h, e)
        return self.out(h).view(x.shape)
