"""The Planner: an encoder and a backbone composed into a LightningModule.

A trajectory is generated as T rows ``(u_t, x_{t+1})`` (controls and next states, both
standardised): (B, T, m + n). The condition is the encoder's embedding of the formula beside
a small MLP embedding of the standardised initial state.
"""

from __future__ import annotations

import math
from typing import Any

import lightning as L
import torch
from torch import Tensor, nn

from ablate.data.module import Normalizer


def paper_schedule(step: int, total: int, lr: float, final_lr: float, fraction: float) -> float:
    """LR multiplier: cosine from lr to final_lr over ``fraction`` of training, then constant."""
    end = max(1, int(total * fraction))
    progress = min(step / end, 1.0)
    return (final_lr + (lr - final_lr) * 0.5 * (1 + math.cos(math.pi * progress))) / lr


class Planner(L.LightningModule):
    """encoder: formulas -> (B, d); backbone: ``loss(x1, cond)``, ``sample(cond, steps)``."""

    def __init__(self, encoder: nn.Module, backbone: nn.Module, normalizer: Normalizer,
                 state_dim: int, control_dim: int, x0_dim: int = 32, lr: float = 5e-4,
                 final_lr: float = 5e-5, decay_fraction: float = 0.9) -> None:
        super().__init__()
        self.encoder, self.backbone, self.normalizer = encoder, backbone, normalizer
        self.state_dim, self.control_dim = state_dim, control_dim
        self.x0_mlp = nn.Sequential(nn.Linear(state_dim, x0_dim), nn.Mish(), nn.Linear(x0_dim, x0_dim))
        self.lr, self.final_lr, self.decay_fraction = lr, final_lr, decay_fraction

    def condition(self, cond_batch: Any, x0: Tensor) -> Tensor:
        """Formula batch and standardised x0 (B, n) -> condition (B, d + x0_dim)."""
        return torch.cat([self.encoder(cond_batch), self.x0_mlp(x0)], dim=-1)

    @staticmethod
    def rows(batch: dict) -> Tensor:
        """Standardised controls (B, T, m) and states (B, T+1, n) -> rows (B, T, m + n)."""
        return torch.cat([batch["controls"], batch["states"][:, 1:]], dim=-1)

    def training_step(self, batch: dict, batch_idx: int) -> Tensor:
        loss = self.backbone.loss(self.rows(batch), self.condition(batch["cond"], batch["x0"]))
        self.log("train/loss", loss, prog_bar=True, batch_size=len(batch["x0"]))
        return loss

    def validation_step(self, batch: dict, batch_idx: int) -> Tensor:
        loss = self.backbone.loss(self.rows(batch), self.condition(batch["cond"], batch["x0"]))
        self.log("val/loss", loss, prog_bar=True, batch_size=len(batch["x0"]))
        return loss

    def configure_optimizers(self):
        optimizer = torch.optim.Adam(self.parameters(), lr=self.lr)
        total = max(1, int(self.trainer.estimated_stepping_batches))
        schedule = torch.optim.lr_scheduler.LambdaLR(
            optimizer, lambda s: paper_schedule(s, total, self.lr, self.final_lr, self.decay_fraction))
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": schedule, "interval": "step"}}

    @torch.no_grad()
    def sample(self, cond_batch: Any, x0: Tensor, samples: int, steps: int,
               generator: torch.Generator | None = None) -> tuple[Tensor, Tensor]:
        """Plans for ONE formula: cond_batch of one formula, x0 (n,) in world units ->
        controls (samples, T, m) and predicted states (samples, T+1, n), in world units."""
        x0n = self.normalizer.encode("states", x0.to(self.device, torch.float32))
        cond = self.condition(cond_batch, x0n[None]).expand(samples, -1)
        rows = self.backbone.sample(cond, steps=steps, generator=generator)
        controls = self.normalizer.decode("controls", rows[..., : self.control_dim])
        states = self.normalizer.decode("states", rows[..., self.control_dim :])
        states = torch.cat([x0.to(states)[None, None].expand(samples, 1, -1), states], dim=1)
        return controls, states
