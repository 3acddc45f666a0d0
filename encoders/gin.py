"""GIN over the formula graph: GINConv layers (sum aggregation) in place of gcn's GCNConv.

Same nodes (8 features, :func:`ablate.stl.encode.graph`), same child -> parent edges, same
depth and width defaults (4 layers of 256), same ReLU after each layer, mean readout and final
Linear (:class:`encoders.gcn.GraphEncoder`). A layer is GIN-0 (Xu et al. 2019, eps fixed at 0):
``h_v' = MLP(h_v + sum of h_u over the operands u of v)``, the MLP Linear -> ReLU -> Linear.
The sum counts operands, so ``A & B & B`` (the OOD duplication) differs from ``A & B`` at
the ``&`` node itself, not only through the readout's node count.
"""

from __future__ import annotations

from torch import nn
from torch_geometric.nn import GINConv

from encoders.base import register
from encoders.gcn import GraphEncoder


def gin_layer(in_dim: int, out_dim: int) -> GINConv:
    """GINConv (sum aggregation, eps = 0) with the MLP Linear(in, out) -> ReLU -> Linear(out, out)."""
    return GINConv(nn.Sequential(nn.Linear(in_dim, out_dim), nn.ReLU(), nn.Linear(out_dim, out_dim)), aggr="add")


@register
class GINEncoder(GraphEncoder):
    """``layers`` GINConv layers (8 -> hidden -> ... -> hidden, sum over operands, a 2-layer
    MLP each), ReLU after each, mean over the nodes of each graph, then Linear(hidden, out_dim).

    Batch: a PyG ``Batch`` with x (N, 8), edge_index (2, E), batch (N,) -> (B, out_dim)."""

    name = "gin"

    def __init__(self, hidden: int = 256, out_dim: int = 256, layers: int = 4) -> None:
        super().__init__(hidden, out_dim, layers, conv=gin_layer)
