"""GRU over the infix token sequence (paper: hidden 256, 4 layers)."""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.nn.utils.rnn import pack_padded_sequence

from ablate.stl.encode import TOKEN_DIM
from encoders.base import register
from encoders.sequence import SequenceEncoder


@register
class GRUEncoder(SequenceEncoder):
    """Multi-layer GRU; the top layer's hidden state at each sequence's last token ->
    Linear(hidden, out_dim). Padding never reaches that state: in fp32 the GRU runs over
    packed sequences; under autocast it runs over the padded batch (the recurrence is causal,
    so the states up to the last token are the same), which torch's bf16 CPU GRU does in 0.29 s
    against 0.38 s packed for a training batch of 256 (and which is slower in fp32).

    Batch: padded tokens (B, L, 14) and lengths (B,) -> (B, out_dim)."""

    name = "gru"

    def __init__(self, hidden: int = 256, out_dim: int = 256, layers: int = 4) -> None:
        super().__init__()
        self.out_dim = out_dim
        self.gru = nn.GRU(TOKEN_DIM, hidden, num_layers=layers, batch_first=True)
        self.readout = nn.Linear(hidden, out_dim)

    def forward(self, batch: tuple[Tensor, Tensor]) -> Tensor:
        """(tokens (B, L, 14), lengths (B,)) -> (B, out_dim)."""
        tokens, lengths = batch
        padded = torch.is_autocast_enabled(tokens.device.type)
        return self.readout(self.last_padded(tokens, lengths) if padded else self.last_packed(tokens, lengths))

    def last_packed(self, tokens: Tensor, lengths: Tensor) -> Tensor:
        """The top layer's state after each sequence's last token, from packed sequences: (B, hidden)."""
        # pack_padded_sequence wants the lengths on the CPU, wherever the tokens are
        packed = pack_padded_sequence(tokens, lengths.cpu(), batch_first=True, enforce_sorted=False)
        _, h_n = self.gru(packed)  # (layers, B, hidden), back in the batch's order
        return h_n[-1]

    def last_padded(self, tokens: Tensor, lengths: Tensor) -> Tensor:
        """The same state read from a run over the padded batch: (B, hidden)."""
        states, _ = self.gru(tokens)  # (B, L, hidden): the top layer at every position
        return states[torch.arange(len(tokens), device=tokens.device), lengths.to(tokens.device) - 1]
