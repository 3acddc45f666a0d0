"""GRU over the infix token sequence (paper: hidden 256, 4 layers)."""

from __future__ import annotations

from torch import Tensor, nn
from torch.nn.utils.rnn import pack_padded_sequence

from ablate.data.collate import collate_sequences
from ablate.stl import Formula
from ablate.stl.encode import TOKEN_DIM, sequence
from encoders.base import Encoder, register


@register
class GRUEncoder(Encoder):
    """Multi-layer GRU over packed sequences (padding never enters the recurrence); the top
    layer's last hidden state -> Linear(hidden, out_dim).

    Batch: padded tokens (B, L, 14) and lengths (B,) -> (B, out_dim)."""

    name = "gru"

    def __init__(self, hidden: int = 256, out_dim: int = 256, layers: int = 4) -> None:
        super().__init__()
        self.out_dim = out_dim
        self.gru = nn.GRU(TOKEN_DIM, hidden, num_layers=layers, batch_first=True)
        self.readout = nn.Linear(hidden, out_dim)

    @staticmethod
    def featurize(formula: Formula) -> Tensor:
        """Formula -> tokens (L, 14), in the order of ``str(formula)``."""
        return sequence(formula)

    @staticmethod
    def collate(items: list[Tensor]) -> tuple[Tensor, Tensor]:
        """Token sequences (L_i, 14) -> zero-padded (B, L_max, 14) and lengths (B,)."""
        return collate_sequences(items)

    def forward(self, batch: tuple[Tensor, Tensor]) -> Tensor:
        """(tokens (B, L, 14), lengths (B,)) -> (B, out_dim)."""
        tokens, lengths = batch
        # pack_padded_sequence wants the lengths on the CPU, wherever the tokens are
        packed = pack_padded_sequence(tokens, lengths.cpu(), batch_first=True, enforce_sorted=False)
        _, h_n = self.gru(packed)  # (layers, B, hidden), back in the batch's order
        return self.readout(h_n[-1])
