"""Transformer over the infix token sequence (paper: d_model 256, 2 heads, 2-4 layers).

Built from Hugging Face ``transformers`` classes configured from scratch: a ``BertConfig`` and a
``BertModel`` with random weights, so nothing is downloaded and no hub is contacted. Tokens are
continuous (14-d), so they enter through a Linear(14, hidden) as ``inputs_embeds``; BERT adds
its learned position embeddings and LayerNorm. Its word-embedding table (vocabulary of one) is
never used and is frozen; the pooler is left out.

Attention is BERT's ``eager`` implementation (softmax of explicit products) by default: for
these short sequences (41 tokens at most in the default dataset) a training batch's forward
and backward take 0.24 s with it against 0.36 s with ``sdpa`` on this project's CPU, where the
fused attention's backward dominates. ``attention: sdpa`` selects the fused one (long
sequences, GPUs); both compute the same function.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ablate.stl.encode import TOKEN_DIM
from encoders.base import register
from encoders.sequence import SequenceEncoder


@register
class TransformerEncoder(SequenceEncoder):
    """Linear(14, hidden) -> BERT encoder with an attention mask over padding -> mean over the
    real tokens -> Linear(hidden, out_dim).

    Batch: padded tokens (B, L, 14) and lengths (B,) -> (B, out_dim); L <= ``max_len``."""

    name = "transformer"

    def __init__(self, hidden: int = 256, out_dim: int = 256, layers: int = 3, heads: int = 2,
                 ffn: int = 512, dropout: float = 0.0, max_len: int = 1024, attention: str = "eager") -> None:
        super().__init__()
        from transformers import BertConfig, BertModel  # heavy import, only when used

        self.out_dim, self.max_len = out_dim, max_len
        config = BertConfig(
            vocab_size=1, pad_token_id=0, type_vocab_size=1,
            hidden_size=hidden, num_hidden_layers=layers, num_attention_heads=heads,
            intermediate_size=ffn, hidden_act="gelu", max_position_embeddings=max_len,
            hidden_dropout_prob=dropout, attention_probs_dropout_prob=dropout,
            attn_implementation=attention,
        )
        self.embed_tokens = nn.Linear(TOKEN_DIM, hidden)
        self.bert = BertModel(config, add_pooling_layer=False)
        self.bert.embeddings.word_embeddings.weight.requires_grad_(False)
        self.readout = nn.Linear(hidden, out_dim)

    def forward(self, batch: tuple[Tensor, Tensor]) -> Tensor:
        """(tokens (B, L, 14), lengths (B,)) -> (B, out_dim)."""
        tokens, lengths = batch
        if tokens.shape[1] > self.max_len:
            raise ValueError(
                f"transformer: sequence of {tokens.shape[1]} tokens exceeds max_len={self.max_len}"
            )
        lengths = lengths.to(tokens.device)
        mask = torch.arange(tokens.shape[1], device=tokens.device) < lengths[:, None]  # (B, L)
        out = self.bert(inputs_embeds=self.embed_tokens(tokens), attention_mask=mask.long())
        h = out.last_hidden_state * mask[..., None]  # padded positions zeroed
        return self.readout(h.sum(1) / lengths[:, None].to(h.dtype))
