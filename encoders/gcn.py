"""GCN over the formula graph (paper: GCNConv layers, 4 hidden layers of 256, ReLU, mean readout).

Nodes are operators and atoms with 8 features (:func:`ablate.stl.encode.graph`); edges point
child -> parent, so messages flow from operands up to their operators.

:class:`GraphEncoder` (here, not registered) is what every encoder over that graph shares:
the featurisation, the batching, the stack of ``layers`` message-passing layers with a ReLU
after each, the mean readout and the final Linear. ``gat``, ``gin`` and ``graph_transformer``
are GraphEncoders with another layer in place of GCNConv.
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


class GraphEncoder(Encoder):
    """Base of the encoders over the formula graph. Not registered; a subclass sets ``name``
    and passes ``conv(in_dim, out_dim)``, the message-passing layer to stack.

    ``layers`` layers (8 -> hidden -> ... -> hidden), ReLU after each, mean over the nodes of
    each graph, then Linear(hidden, out_dim). Parameters: ``convs.{k}.*`` and ``readout.*``.

    Batch: a PyG ``Batch`` with x (N, 8), edge_index (2, E), batch (N,) -> (B, out_dim).
    Every GraphEncoder's features are the same function (``GraphEncoder.featurize``), so the
    data module caches them once for all of them."""

    def __init__(self, hidden: int, out_dim: int, layers: int,
                 conv: Callable[[int, int], nn.Module]) -> None:
        super().__init__()
        if layers < 1:
            raise ValueError(f"{self.name}: layers must be >= 1, got {layers}")
        self.out_dim = out_dim
        dims = [NODE_DIM] + [hidden] * layers
        self.convs = nn.ModuleList(conv(a, b) for a, b in pairwise(dims))
        self.readout = nn.Linear(hidden, out_dim)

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
        for conv in self.convs:
            h = conv(h, batch.edge_index).relu()
        return self.readout(global_mean_pool(h, batch.batch, size=batch.num_graphs))


@register
class GCNEncoder(GraphEncoder):
    """``layers`` GCNConv layers (8 -> hidden -> ... -> hidden), ReLU after each, mean over the
    nodes of each graph, then Linear(hidden, out_dim).

    Batch: a PyG ``Batch`` with x (N, 8), edge_index (2, E), batch (N,) -> (B, out_dim)."""

    name = "gcn"

    def __init__(self, hidden: int = 256, out_dim: int = 256, layers: int = 4) -> None:
        super().__init__(hidden, out_dim, layers, conv=GCNConv)
