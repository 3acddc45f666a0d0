"""GAT over the formula graph: GATv2Conv layers in place of gcn's GCNConv, all else as gcn.

Same nodes (8 features, :func:`ablate.stl.encode.graph`), same child -> parent edges, same
depth and width defaults (4 layers of 256), same ReLU after each layer, mean readout and final
Linear (:class:`encoders.gcn.GraphEncoder`). Each node attends over its operands and itself
(GATv2's self-loops) with ``heads`` heads of ``hidden // heads`` channels, concatenated.
"""

from __future__ import annotations

from torch_geometric.nn import GATv2Conv

from encoders.base import register
from encoders.gcn import GraphEncoder


@register
class GATEncoder(GraphEncoder):
    """``layers`` GATv2Conv layers (8 -> hidden -> ... -> hidden, ``heads`` concatenated heads
    of hidden // heads), ReLU after each, mean over the nodes of each graph, then
    Linear(hidden, out_dim).

    Batch: a PyG ``Batch`` with x (N, 8), edge_index (2, E), batch (N,) -> (B, out_dim)."""

    name = "gat"

    def __init__(self, hidden: int = 256, out_dim: int = 256, layers: int = 4, heads: int = 4) -> None:
        if heads < 1 or hidden % heads:
            raise ValueError(f"gat: hidden={hidden} must be a multiple of heads={heads} (>= 1)")
        super().__init__(hidden, out_dim, layers, conv=lambda a, b: GATv2Conv(a, b // heads, heads=heads))
