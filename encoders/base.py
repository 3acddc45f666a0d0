"""The encoder interface and its registry.

An encoder turns STL formulas into condition vectors in three steps:

- ``featurize(formula)``: one formula -> CPU tensors (or a PyG ``Data``). Static and a pure
  function of the formula: the data module calls it once per formula and caches the result
  under the function's qualified name, so it must not depend on constructor arguments.
- ``collate(items)``: a list of featurized formulas -> one batch (static, CPU).
- ``forward(batch)``: the batch, moved to the model's device -> (B, out_dim).
"""

from __future__ import annotations

from typing import Any, ClassVar

import torch
from torch import Tensor, nn

from ablate.registry import Registry
from ablate.stl import Formula


def to_device(batch: Any, device: torch.device | str) -> Any:
    """``batch`` with every tensor on ``device``: anything with ``.to`` (tensors, PyG batches,
    :class:`TreeBatch`-like objects) is moved, tuples, lists and dicts are walked."""
    if hasattr(batch, "to"):
        return batch.to(device)
    if isinstance(batch, (tuple, list)):
        return type(batch)(to_device(b, device) for b in batch)
    if isinstance(batch, dict):
        return {k: to_device(v, device) for k, v in batch.items()}
    return batch


class Encoder(nn.Module):
    """Base class: formulas -> (B, out_dim). Subclasses set ``name`` (= their file name),
    ``out_dim``, and implement the three methods below."""

    name: ClassVar[str]
    out_dim: int

    @staticmethod
    def featurize(formula: Formula) -> Any:
        """One formula -> encoder input on the CPU (no parameters involved)."""
        raise NotImplementedError

    @staticmethod
    def collate(items: list) -> Any:
        """Featurized formulas -> one batch."""
        raise NotImplementedError

    def forward(self, batch: Any) -> Tensor:
        """A collated batch -> (B, out_dim)."""
        raise NotImplementedError

    def to_device(self, batch: Any, device: torch.device | str | None = None) -> Any:
        """``batch`` moved to ``device`` (default: where this encoder's parameters are)."""
        if device is None:
            device = next(self.parameters()).device
        return to_device(batch, device)

    def embed(self, formulas: list[Formula]) -> Tensor:
        """Convenience: featurize, collate, move and encode: -> (len(formulas), out_dim)."""
        batch = self.collate([self.featurize(f) for f in formulas])
        return self(self.to_device(batch))


ENCODERS: Registry[type[Encoder]] = Registry("encoder", base=Encoder)
"""Every encoder, by ``name``; ``ENCODERS[name]`` of an unknown name lists the choices."""

register = ENCODERS.register
"""Class decorator: add an encoder (an :class:`Encoder`) to the registry under ``cls.name``; a
name another encoder has is refused."""

make = ENCODERS.make
"""``make(name, **kwargs)``: the encoder registered as ``name``, built with ``kwargs``; an
unknown name lists the choices."""
