"""Batching helpers shared by the encoders' ``collate`` (PyG graphs, padded token sequences).

Light: torch only at import (PyG when graphs are batched), no Lightning."""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor


def collate_graphs(items: list) -> Any:
    """PyG graphs -> one ``Batch`` (x (N, 8), edge_index, batch (N,))."""
    from torch_geometric.data import Batch

    return Batch.from_data_list(items)


def collate_sequences(items: list[Tensor]) -> tuple[Tensor, Tensor]:
    """Token sequences (L_i, D) -> padded (B, L_max, D) and lengths (B,)."""
    lengths = torch.tensor([len(x) for x in items])
    return torch.nn.utils.rnn.pad_sequence(items, batch_first=True), lengths
