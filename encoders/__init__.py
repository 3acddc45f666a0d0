"""STL encoders, picked by name: ``make("treelstm", hidden=128)``.

Config name = registry key = file name: ``gcn`` -> ``encoders/gcn.py`` -> ``GCNEncoder``.
Every encoder has the same tiny interface (:class:`encoders.base.Encoder`): ``featurize`` one
formula, ``collate`` a list of them, ``forward`` a batch to ``(B, out_dim)``. Members: GCN, GAT,
GIN and graph_transformer (graph), GRU and Transformer (token sequence), TreeLSTM (syntax tree),
treelstm_hop (the reference code's stacked one-hop child-sum layers over the graph),
lm (a pretrained sentence encoder over the formula text; its weights come with the ``lm``
extra) and goal (the objects only, for the goal-conditioned baselines).
"""

from __future__ import annotations

from encoders import gat, gcn, gin, goal, graph_transformer, gru, lm, transformer, treelstm, treelstm_hop  # noqa: F401  (fill the registry)
from encoders.base import ENCODERS, Encoder, make, register, to_device

__all__ = ["ENCODERS", "Encoder", "make", "register", "to_device"]
