"""Graph transformer over the formula graph: TransformerConv layers in place of gcn's GCNConv.

Same nodes (8 features, :func:`ablate.stl.encode.graph`), same child -> parent edges, same
depth and width defaults (4 layers of 256), same ReLU after each layer, mean readout and final
Linear (:class:`encoders.gcn.GraphEncoder`). A layer (Shi et al. 2021, PyG ``TransformerConv``)
is scaled dot-product attention of each node over its operands, ``heads`` heads of
``hidden // heads`` channels concatenated, plus a linear skip of the node's own features
(``root_weight``); a leaf (an atom) has no operands and keeps only its skip term.
Attention is over the graph's edges only: there are no positional encodings, so the
embedding does not depend on how the nodes are numbered.
"""

from __future__ import annotations

from torch_geometric.nn import TransformerConv

from encoders.base import register
from encoders.gcn import GraphEncoder


@register
class GraphTransformerEncoder(GraphEncoder):
    """``layers`` TransformerConv layers (8 -> hidden -> ... -> hidden, ``heads`` concatenated
    heads of hidden // heads, root skip), ReLU after each, mean over the nodes of each graph,
    then Linear(hidden, out_dim).

    Batch: a PyG ``Batch`` with x (N, 8), edge_index (2, E), batch (N,) -> (B, out_dim)."""

    name = "graph_transformer"

    def __init__(self, hidden: int = 256, out_dim: int = 256, layers: int = 4, heads: int = 4) -> None:
        if heads < 1 or hidden % heads:
            raise ValueError(f"graph_transformer: hidden={hidden} must be a multiple of heads={heads} (>= 1)")
        super().__init__(hidden, out_dim, layers,
                         conv=lambda a, b: TransformerConv(a, b // heads, heads=heads))
