"""The token-sequence featurisation the sequence encoders (GRU, Transformer) share.

A formula is read as its infix token sequence (L, 14), in the order of ``str(formula)``
(:func:`ablate.stl.encode.sequence`); a batch is those sequences zero-padded to the longest,
(B, L_max, 14), with their lengths (B,) (:func:`encoders.collate.collate_sequences`).
"""

from __future__ import annotations

from torch import Tensor

from ablate.stl import Formula
from ablate.stl.encode import sequence
from encoders.base import Encoder
from encoders.collate import collate_sequences

__all__ = ["SequenceEncoder"]


class SequenceEncoder(Encoder):
    """Base of the encoders over the token sequence: ``featurize`` and ``collate`` below.
    Not registered; subclasses set ``name`` and ``out_dim`` and implement ``forward`` on
    (tokens (B, L, 14), lengths (B,)).

    Both encoders' features are the same function (``SequenceEncoder.featurize``), so the data
    module caches them once for either."""

    @staticmethod
    def featurize(formula: Formula) -> Tensor:
        """Formula -> tokens (L, 14), in the order of ``str(formula)``."""
        return sequence(formula)

    @staticmethod
    def collate(items: list[Tensor]) -> tuple[Tensor, Tensor]:
        """Token sequences (L_i, 14) -> zero-padded (B, L_max, 14) and lengths (B,)."""
        return collate_sequences(items)
