"""GCN over the formula graph (paper: GCNConv layers of 256, ReLU between, mean readout).

Nodes are operators and atoms with 8 features (:func:`ablate.stl.encode.graph`); edges point
child -> parent, so messages flow from operands up to their operators.

:class:`GraphEncoder` (here, not registered) is what every encoder over that graph shares:
the featurisation, the batching, the stack of ``layers`` message-passing layers, the mean over
each graph's nodes and the readout. ``gat``, ``gin`` and ``graph_transformer`` are
GraphEncoders with another layer in place of GCNConv (and this project's design below).

Two designs, by two keys (``ablate config`` shows them):

- this project's (the defaults): ReLU after every layer (``last_activation: relu``), then the
  mean and a Linear(hidden, out_dim) head (``readout: linear``);
- the reference code's (``protocol=paper``: 5 layers, ``last_activation: none``, ``readout:
  mean``; mengyuest/TeLoGraF ``z_models.py`` GCN, dims ``[8] + [256]*4 + [256]``): ReLU
  between the layers but not after the last, the last layer's width is ``out_dim``, and the
  mean over the nodes is the embedding, no head.
"""

from __future__ import annotations

from itertools import pairwise
from typing import Any, Callable

from torch import Tensor, nn
from torch_geometric.data import Batch, Data
from torch_geometric.nn import GCNConv, global_mean_pool

from ablate.stl import Formula
from ablate.stl.encode import NODE_DIM, graph
from encoders.base import Encoder, register
from encoders.collate import collate_graphs

__all__ = ["GCNEncoder", "GraphEncoder"]


READOUTS = ("linear", "mean")
LAST_ACTIVATIONS = ("relu", "none")


class GraphEncoder(Encoder):
    """Base of the encoders over the formula graph. Not registered; a subclass sets ``name``
    and passes ``conv(in_dim, out_dim)``, the message-passing layer to stack.

    ``readout="linear"``: ``layers`` layers (8 -> hidden -> ... -> hidden), mean over the nodes
    of each graph, then Linear(hidden, out_dim); parameters ``convs.{k}.*`` and ``readout.*``.
    ``readout="mean"``: ``layers`` layers (8 -> hidden -> ... -> hidden -> out_dim), the mean
    over the nodes of each graph is the output; parameters ``convs.{k}.*`` only. ReLU after
    every layer but the last, and after the last too where ``last_activation="relu"``.

    Batch: a PyG ``Batch`` with x (N, 8), edge_index (2, E), batch (N,) -> (B, out_dim).
    Every GraphEncoder's features are the same function (``GraphEncoder.featurize``), so the
    data module caches them once for all of them."""

    def __init__(self, hidden: int, out_dim: int, layers: int, conv: Callable[[int, int], nn.Module],
                 last_activation: str = "relu", readout: str = "linear") -> None:
        super().__init__()
        if layers < 1:
            raise ValueError(f"{self.name}: layers must be >= 1, got {layers}")
        if readout not in READOUTS:
            raise ValueError(f"{self.name}: readout={readout!r}; choose one of {', '.join(READOUTS)}")
        if last_activation not in LAST_ACTIVATIONS:
            raise ValueError(f"{self.name}: last_activation={last_activation!r}; "
                             f"choose one of {', '.join(LAST_ACTIVATIONS)}")
        self.out_dim, self.last_relu = out_dim, last_activation == "relu"
        last = hidden if readout == "linear" else out_dim
        dims = [NODE_DIM] + [hidden] * (layers - 1) + [last]
        self.convs = nn.ModuleList(conv(a, b) for a, b in pairwise(dims))
        self.readout = nn.Linear(hidden, out_dim) if readout == "linear" else nn.Identity()

    @staticmethod
    def featurize(formula: Formula) -> Data:
        """Formula -> PyG ``Data`` (x (N, 8), edge_index (2, N - 1) child -> parent)."""
        return graph(formula)

    @staticmethod
    def collate(items: list[Data]) -> Batch:
        """Graphs -> one disjoint-union ``Batch`` with its ``batch`` vector (N,)."""
        return collate_graphs(items)

    def forward(self, batch: Any) -> Tensor:
        """PyG batch -> (B, out_dim)."""
        h = batch.x
        for k, conv in enumerate(self.convs):
            h = conv(h, batch.edge_index)
            if self.last_relu or k < len(self.convs) - 1:
                h = h.relu()
        return self.readout(global_mean_pool(h, batch.batch, size=batch.num_graphs))


@register
class GCNEncoder(GraphEncoder):
    """``layers`` GCNConv layers, the mean over the nodes of each graph, and the readout of
    :class:`GraphEncoder` (defaults: ReLU after each layer and a Linear head; the reference's:
    ``last_activation="none"``, ``readout="mean"``).

    Batch: a PyG ``Batch`` with x (N, 8), edge_index (2, E), batch (N,) -> (B, out_dim)."""

    name = "gcn"

    def __init__(self, hidden: int = 256, out_dim: int = 256, layers: int = 4,
                 last_activation: str = "relu", readout: str = "linear") -> None:
        super().__init__(hidden, out_dim, layers, conv=GCNConv, last_activation=last_activation, readout=readout)
