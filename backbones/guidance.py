"""Gradient guidance for flow sampling (CTG, LTLDoG): in the last ``guide_steps`` Euler steps,
a few gradient steps on a cost of the current sample.

Written as a :data:`backbones.Guide` (a velocity correction), so the flow sampler stays
unchanged: a correction of ``N * (y - x)``, where ``y`` is ``x`` after ``iters`` steps of
gradient descent on ``cost`` and N the number of Euler steps, moves the Euler update from
``x + v / N`` to ``y + v / N``. The sampler tells the guide which step it is at (its
:class:`backbones.SamplerStep`). With ``scale = 0`` (or outside the last steps) the correction
is exactly zero, so guided and unguided samples agree bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from backbones import Guide, SamplerStep

Cost = Callable[[Tensor], Tensor]  # standardised rows (B, T, C) -> per-sample cost (B,)


def gradient_guide(cost: Cost, guide_steps: int, iters: int, lr: float, scale: float = 1.0) -> Guide:
    """A guide(x, step) applying ``iters`` steps of ``x -= scale * lr * grad cost(x)`` at the
    sampler's last ``guide_steps`` Euler steps (``step.index >= step.total - guide_steps``)."""

    def guide(x: Tensor, step: SamplerStep) -> Tensor:
        if scale == 0 or iters == 0 or step.index < step.total - guide_steps:
            return torch.zeros_like(x)
        y = x.detach().clone()
        for _ in range(iters):
            y.requires_grad_(True)
            (grad,) = torch.autograd.grad(cost(y).sum(), y)
            y = (y - scale * lr * grad).detach()
        return (y - x) * step.total

    return guide
