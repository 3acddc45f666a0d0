"""Gradient guidance for flow sampling (CTG, LTLDoG): in the last ``guide_steps`` Euler steps,
a few gradient steps on a cost of the current sample.

Written as a :data:`backbones.flow.Guide` (a velocity correction), so the flow sampler stays
unchanged: a correction of ``steps * (y - x)``, where ``y`` is ``x`` after ``iters`` steps of
gradient descent on ``cost``, moves the Euler update from ``x + v / steps`` to ``y + v / steps``.
With ``scale = 0`` (or outside the last steps) the correction is exactly zero, so guided and
unguided samples agree bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

Cost = Callable[[Tensor], Tensor]  # standardised rows (B, T, C) -> per-sample cost (B,)


def gradient_guide(cost: Cost, steps: int, guide_steps: int, iters: int, lr: float, scale: float = 1.0):
    """A guide(x, t) applying ``iters`` steps of ``x -= scale * lr * grad cost(x)`` when the
    Euler step index ``round(t * steps)`` is among the last ``guide_steps``."""
    first = steps - guide_steps

    def guide(x: Tensor, t: Tensor) -> Tensor:
        if scale == 0 or iters == 0 or round(float(t[0]) * steps) < first:
            return torch.zeros_like(x)
        y = x.detach().clone()
        for _ in range(iters):
            y.requires_grad_(True)
            (grad,) = torch.autograd.grad(cost(y).sum(), y)
            y = (y - scale * lr * grad).detach()
        return (y - x) * steps

    return guide
