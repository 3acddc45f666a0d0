"""Generative backbones over trajectories, picked by name: ``make("flow", channels=4)``.

Config name = registry key = file name (``flow`` -> ``backbones/flow.py`` -> ``FlowMatching``).
Every backbone is a :class:`Backbone` (an ``nn.Module``) with the same small interface:

- ``loss(x1, cond) -> scalar``: training loss on clean trajectories x1: (B, T, C), cond: (B, D),
  a mean squared error over (B, T, C), each channel weighted by ``set_channel_weights`` (uniform
  unless set: ``model.channel_weights``);
- ``sample(cond, steps, guide=None, generator=None) -> (B, T, C)``;

and two optional capabilities, declared by the class (the planner asks the declaration, not
``hasattr``): ``guided`` backbones build a guide for a formula (``guide(formula, env, x0,
planner, steps)``), and ``auxiliary_loss`` adds a training loss of the backbone's own (None:
none).

The ``guide`` argument of ``sample`` is an optional :data:`Guide`, called as ``guide(x, step)``
with the current sample x: (B, T, C) and where the sampler is, a :class:`SamplerStep` (its step
index, the number of steps, the network's normalised time t: (B,) in [0, 1]), returning a
correction (B, T, C); it is evaluated with gradients enabled (a guide may differentiate a cost
with respect to x), and a guide returning zeros reproduces the unguided samples exactly.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import torch
from torch import Tensor, nn

from ablate.registry import Registry


@dataclass(frozen=True)
class SamplerStep:
    """Where a sampler is when it calls its guide: step ``index`` (0-based, in the order the
    sampler runs them) of ``total``, at the network's normalised time ``t``: (B,) in [0, 1]."""

    index: int
    total: int
    t: Tensor


Guide = Callable[[Tensor, SamplerStep], Tensor]  # guide(x (B, T, C), step) -> correction (B, T, C)


class Backbone(nn.Module, ABC):
    """Base class of every registered backbone: subclasses set ``name`` (= their file name) and
    implement :meth:`loss` and :meth:`sample`; a guided one sets ``guided = True`` and
    implements :meth:`guide`; one with a training loss of its own overrides
    :meth:`auxiliary_loss`."""

    name: ClassVar[str]
    guided: ClassVar[bool] = False  # True: guide() builds a guide for a formula

    def __init__(self) -> None:
        super().__init__()
        # (C,) loss weight per channel, mean 1, or None (uniform); not saved: the config sets it
        self.register_buffer("channel_weights", None, persistent=False)

    def set_channel_weights(self, weights: Sequence[float] | None) -> None:
        """Weight channel c of the training loss by ``weights[c] / mean(weights)`` (None:
        uniform), the reference code's per-channel loss mask (its AntMaze: xy 1, torques 0.05)."""
        if weights is None:
            self.channel_weights = None
            return
        w = torch.as_tensor(list(weights), dtype=torch.float32)
        if w.ndim != 1 or not len(w) or not torch.isfinite(w).all() or (w < 0).any() or w.sum() <= 0:
            raise ValueError(f"channel weights must be finite, >= 0 and not all 0, got {list(weights)}")
        self.channel_weights = w / w.mean()

    def mse(self, prediction: Tensor, target: Tensor) -> Tensor:
        """Mean over (B, T, C) of the squared error, each channel weighted by
        ``channel_weights`` (mean 1) where set: ``mean(err^2 * w / mean(w))``."""
        squared = (prediction - target).square()
        if self.channel_weights is None:
            return squared.mean()
        return (squared * self.channel_weights.to(squared.dtype)).mean()

    @abstractmethod
    def loss(self, x1: Tensor, cond: Tensor) -> Tensor:
        """Scalar training loss on clean trajectories x1: (B, T, C) given cond: (B, cond_dim)."""

    @abstractmethod
    def sample(self, cond: Tensor, steps: int, guide: Guide | None = None,
               generator: torch.Generator | None = None) -> Tensor:
        """Trajectories (B, T, C) for cond: (B, cond_dim), in ``steps`` sampler steps, each
        corrected by ``guide`` (when given), the noise drawn from ``generator``."""

    def guide(self, formula: Any, env: Any, x0: Tensor, planner: Any, steps: int) -> Guide:
        """The guide of a ``guided`` backbone for one formula and initial state x0 (n,) (world
        units), for sampling with ``steps`` steps; ``planner`` decodes rows."""
        raise NotImplementedError(f"backbone {self.name!r} is not guided")

    def auxiliary_loss(self, rows: Tensor, formulas: list[str], planner: Any) -> Tensor | None:
        """A training loss of the backbone's own on the rows (B, T, C) of the formulas (B STL
        texts), added to :meth:`loss` (a scalar); None (the default): none."""
        return None


def _named_after_its_file(name: str, cls: type) -> None:
    module = cls.__module__.rsplit(".", 1)[-1]
    if name != module:
        raise ValueError(f"backbone {cls.__name__} is named {name!r} but lives in {module}.py")


BACKBONES: Registry[type[Backbone]] = Registry("backbone", base=Backbone, check=_named_after_its_file)
"""Every backbone, by ``name``; ``BACKBONES[name]`` of an unknown name lists the choices."""

register = BACKBONES.register
"""Class decorator: add a backbone (a :class:`Backbone`) under ``cls.name``, which must be its
file's name; a name another backbone has is refused."""

make = BACKBONES.make
"""``make(name, **kwargs)``: the backbone registered as ``name``, built with ``kwargs``; an
unknown name lists the choices."""


from backbones import ctg, ddpm, flow, ltldog  # noqa: E402, F401  (fill the registry)

__all__ = ["BACKBONES", "Backbone", "Guide", "SamplerStep", "make", "register"]
