"""The Planner: an encoder and a backbone composed into a LightningModule.

A trajectory is generated as T rows ``(u_t, x_{t+1})`` (controls and next states, both
standardised): (B, T, m + n); with ``states_only`` (the reference's ``--partial_xy``, for the
simulated mazes) as T rows of the next positions ``(x, y)``: (B, T, 2), the rest of each state
completed by the env (``env.states_from_positions``: velocities from the positions) and the
controls left to the env's tracker (zeros). The condition is the encoder's embedding of the
formula beside a small MLP embedding of the standardised initial state.
"""

from __future__ import annotations

import math
from typing import Any

import lightning as L
import torch
from torch import Tensor, nn

from ablate.data.module import Normalizer
from ablate.precision import autocast
from backbones import Backbone


def paper_schedule(step: int, total: int, lr: float, final_lr: float, fraction: float) -> float:
    """LR multiplier: cosine from lr to final_lr over ``fraction`` of training, then constant."""
    end = max(1, int(total * fraction))
    progress = min(step / end, 1.0)
    return (final_lr + (lr - final_lr) * 0.5 * (1 + math.cos(math.pi * progress))) / lr


def adam(params, lr: float) -> torch.optim.Adam:
    """The Planner's optimiser: Adam, fused (one kernel for all parameters; the same update as
    torch's default loop, a quarter of its time on 4.5M parameters here)."""
    return torch.optim.Adam(params, lr=lr, fused=True)


class NonFiniteLossError(ValueError):
    """Training produced a NaN or infinite loss (a learning rate far too high, bad data)."""


class Planner(L.LightningModule):
    """encoder: formulas -> (B, d); backbone: a :class:`backbones.Backbone` (``loss(x1, cond)``,
    ``sample(cond, steps)``, and the capabilities it declares: ``guided``, ``auxiliary_loss``)."""

    def __init__(self, encoder: nn.Module, backbone: Backbone, normalizer: Normalizer,
                 state_dim: int, control_dim: int, x0_dim: int = 32, lr: float = 5e-4,
                 final_lr: float = 5e-5, decay_fraction: float = 0.9, complete_states=None) -> None:
        """``complete_states``: positions (B, T+1, 2) in world units -> states (B, T+1, n), the
        env's (``env.states_from_positions``); given, the planner plans positions only."""
        super().__init__()
        if not isinstance(backbone, Backbone):
            raise TypeError(f"the planner's backbone must be a backbones.Backbone, got {type(backbone).__name__}")
        self.encoder, self.backbone, self.normalizer = encoder, backbone, normalizer
        self.state_dim, self.control_dim = state_dim, control_dim
        self.x0_mlp = nn.Sequential(nn.Linear(state_dim, x0_dim), nn.Mish(), nn.Linear(x0_dim, x0_dim))
        self.lr, self.final_lr, self.decay_fraction = lr, final_lr, decay_fraction
        self.complete_states = complete_states
        self.channels = 2 if complete_states is not None else control_dim + state_dim  # of a row

    def condition(self, cond_batch: Any, x0: Tensor, index: Tensor | None = None) -> Tensor:
        """Formula batch (U formulas) and standardised x0 (B, n) -> condition (B, d + x0_dim).
        ``index`` (B,): the formula of each row (each distinct formula encoded once); None:
        row b reads formula b (U = B)."""
        embedding = self.encoder(cond_batch)  # (U, d)
        if index is not None:
            embedding = embedding[index]
        return torch.cat([embedding, self.x0_mlp(x0)], dim=-1)

    def batch_condition(self, batch: dict) -> Tensor:
        """The condition (B, d + x0_dim) of a training batch (its ``cond``, ``cond_index``, ``x0``)."""
        return self.condition(batch["cond"], batch["x0"], batch.get("cond_index"))

    def rows(self, batch: dict) -> Tensor:
        """Standardised controls (B, T, m) and states (B, T+1, n) -> rows (B, T, m + n), or
        the next positions (B, T, 2) where the planner plans positions only."""
        if self.complete_states is not None:
            return batch["states"][:, 1:, :2]
        return torch.cat([batch["controls"], batch["states"][:, 1:]], dim=-1)

    def _loss(self, batch: dict, stage: str) -> Tensor:
        rows = self.rows(batch)
        loss = self.backbone.loss(rows, self.batch_condition(batch))
        # epoch-level (val) values are averaged over DDP processes, so that every process
        # and the best checkpoint see the same val/loss; a no-op in one process
        log = {"batch_size": len(batch["x0"]), "sync_dist": stage == "val"}
        aux = self.backbone.auxiliary_loss(rows, batch["formula"], self)  # e.g. LTLDoG's score predictor
        if aux is not None:
            self.log(f"{stage}/generative_loss", loss, **log)
            self.log(f"{stage}/auxiliary_loss", aux, **log)
            loss = loss + aux
        self.log(f"{stage}/loss", loss, prog_bar=True, **log)
        if stage == "train":
            self._stop_unless_finite(loss)
        return loss

    def _stop_unless_finite(self, loss: Tensor) -> None:
        """Stop training at the first non-finite training loss (in every DDP process at once):
        the checkpoints keep the last finite epoch and nothing is evaluated."""
        bad = not bool(torch.isfinite(loss.detach()))
        if self._trainer is not None:
            bad = self.trainer.strategy.reduce_boolean_decision(bad, all=False)
        if bad:
            raise NonFiniteLossError(
                f"training stopped: the training loss is {float(loss.detach())} at epoch {self.current_epoch}, step "
                f"{self.global_step}; no results written (lower optim.lr, now {self.lr:g}, or check the data)")

    def training_step(self, batch: dict, batch_idx: int) -> Tensor:
        return self._loss(batch, "train")

    def validation_step(self, batch: dict, batch_idx: int) -> Tensor:
        return self._loss(batch, "val")

    def decode(self, rows: Tensor, x0: Tensor) -> tuple[Tensor, Tensor]:
        """Standardised rows (B, T, m + n) and x0 (n,) in world units -> controls (B, T, m)
        and states (B, T+1, n) with x0 first, in world units (differentiable). Positions-only
        rows (B, T, 2) give zero controls and the env's completed states."""
        if self.complete_states is not None:
            norm = self.normalizer
            xy = rows * norm.std["states"][:2].to(rows) + norm.mean["states"][:2].to(rows)
            xy = torch.cat([x0[:2].to(xy)[None, None].expand(len(rows), 1, -1), xy], dim=1)
            states = self.complete_states(xy)
            states = torch.cat([x0.to(states)[None, None].expand(len(rows), 1, -1), states[:, 1:]], dim=1)
            return rows.new_zeros(len(rows), rows.shape[1], self.control_dim), states
        controls = self.normalizer.decode("controls", rows[..., : self.control_dim])
        states = self.normalizer.decode("states", rows[..., self.control_dim :])
        states = torch.cat([x0.to(states)[None, None].expand(len(rows), 1, -1), states], dim=1)
        return controls, states

    def configure_optimizers(self):
        optimizer = adam(self.parameters(), self.lr)
        total = max(1, int(self.trainer.estimated_stepping_batches))
        schedule = torch.optim.lr_scheduler.LambdaLR(
            optimizer, lambda s: paper_schedule(s, total, self.lr, self.final_lr, self.decay_fraction))
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": schedule, "interval": "step"}}

    @torch.no_grad()
    def sample(self, cond_batch: Any, x0: Tensor, samples: int, steps: int,
               generator: torch.Generator | None = None, formula=None, env=None,
               dtype: torch.dtype | None = None) -> tuple[Tensor, Tensor]:
        """Plans for ONE formula: cond_batch of one formula, x0 (n,) in world units ->
        controls (samples, T, m) and predicted states (samples, T+1, n), in world units, fp32.

        A guided backbone (``backbone.guided``: its ``guide(formula, env, x0, planner, steps)``
        builds the guide) is guided when ``formula`` and ``env`` are given.
        ``dtype=torch.bfloat16`` runs the networks under autocast; the noise, the Euler / DDPM
        updates and any guidance stay fp32."""
        x0 = x0.to(self.device, torch.float32)
        with autocast(self.device, dtype):
            cond = self.condition(cond_batch, self.normalizer.encode("states", x0)[None])
        cond = cond.float().expand(samples, -1)
        guide = None
        if formula is not None and env is not None and self.backbone.guided:
            guide = self.backbone.guide(formula, env, x0, self, steps)
        with autocast(self.device, dtype):
            rows = self.backbone.sample(cond, steps=steps, guide=guide, generator=generator)
        return self.decode(rows.float(), x0)
