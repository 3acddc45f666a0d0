"""The reference code's "TreeLSTM": stacked one-hop child-sum layers over the formula graph.

mengyuest/TeLoGraF (``z_models.py`` TreeLSTMNet, ``--hashi_gnn``) stacks ``layers`` = 4
child-sum TreeLSTM cells, each of which reads, at every node j at once, the hidden and cell
states its children k in C(j) had after the previous layer (zeros before the first):

    h_tilde_j = sum over k in C(j) of h_k
    i_j = relu(W_i x_j + U_i h_tilde_j + b_i)        o_j alike, u_j with tanh
    f_jk = relu(W_f x_j + U_f h_k + b_f)             one forget gate per child k
    c_j = i_j * u_j + sum_k f_jk * c_k,              h_j = o_j * tanh(c_j)

with ReLU where Tai et al. (2015) have sigmoid gates. So information travels one edge per
layer (a gated 4-hop message passing, not a bottom-up tree: ``treelstm`` is that one); every
layer reads the raw node features x. The embedding is the mean of the last layer's h over the
nodes of each formula, then Linear(hidden, out_dim) (the reference's ``hid_proj``).

Node features (14): the node type one-hot in the reference's slots (not, and, or, eventually,
always, until; a round atom is all zeros there), slot 6, which the reference leaves unused,
marking a square atom (Box / Cube; the reference has none), then this project's 7 other graph
features ``[t_start, t_end, x, y, z, r, is_left_child_of_until]``
(:func:`ablate.stl.encode.node_features`; the reference writes the last one as 1 / -1).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch_geometric.data import Batch, Data
from torch_geometric.nn import global_mean_pool

from ablate.stl import Formula
from ablate.stl.encode import NODE_DIM, SQUARE_ATOM, graph
from encoders.base import Encoder, register
from encoders.collate import collate_graphs

# node type id (ablate.stl.encode) -> one-hot slot; round atoms (8) and True (10) get none
TYPE_SLOT = {2: 0, 0: 1, 1: 2, 5: 3, 6: 4, 7: 5, SQUARE_ATOM: 6}
TYPE_SLOTS = 7
HOP_NODE_DIM = TYPE_SLOTS + NODE_DIM - 1  # 14


class HopCell(nn.Module):
    """One child-sum layer over all nodes at once: x (N, 14), the previous layer's h and c
    (N, H), edges child -> parent (2, E) -> new h and c (N, H)."""

    def __init__(self, hidden: int) -> None:
        super().__init__()
        self.hidden = hidden
        self.iou_x = nn.Linear(HOP_NODE_DIM, 3 * hidden)  # W_i, W_o, W_u and their biases
        self.iou_h = nn.Linear(hidden, 3 * hidden, bias=False)  # U_i, U_o, U_u
        self.f_x = nn.Linear(HOP_NODE_DIM, hidden)  # W_f, b_f
        self.f_h = nn.Linear(hidden, hidden, bias=False)  # U_f

    def forward(self, x: Tensor, h: Tensor, c: Tensor, edge_index: Tensor) -> tuple[Tensor, Tensor]:
        child, parent = edge_index
        h_sum = torch.zeros_like(h).index_add(0, parent, h[child])  # (N, H): children's h summed
        i, o, u = (self.iou_x(x) + self.iou_h(h_sum)).chunk(3, dim=-1)
        f = torch.relu(self.f_x(x)[parent] + self.f_h(h[child]))  # (E, H), one gate per child
        c_new = torch.relu(i) * torch.tanh(u) + torch.zeros_like(c).index_add(0, parent, f * c[child])
        return torch.relu(o) * torch.tanh(c_new), c_new


@register
class TreeLSTMHopEncoder(Encoder):
    """``layers`` one-hop child-sum layers (ReLU gates) -> mean over each formula's nodes ->
    Linear(hidden, out_dim). Parameters: ``cells.{k}.*`` and ``readout.*``.

    Batch: a PyG ``Batch`` with x (N, 14), edge_index (2, E) child -> parent, batch (N,)
    -> (B, out_dim)."""

    name = "treelstm_hop"

    def __init__(self, hidden: int = 256, out_dim: int = 256, layers: int = 4) -> None:
        super().__init__()
        if layers < 1:
            raise ValueError(f"{self.name}: layers must be >= 1, got {layers}")
        self.hidden, self.out_dim = hidden, out_dim
        self.cells = nn.ModuleList(HopCell(hidden) for _ in range(layers))
        self.readout = nn.Linear(hidden, out_dim)

    @staticmethod
    def featurize(formula: Formula) -> Data:
        """Formula -> PyG ``Data``: x (N, 14) (type one-hot, then the 7 other graph features),
        edge_index (2, N - 1) child -> parent."""
        data = graph(formula)
        onehot = torch.zeros(data.num_nodes, TYPE_SLOTS)
        for node, kind in enumerate(data.x[:, 0].long().tolist()):
            if kind in TYPE_SLOT:
                onehot[node, TYPE_SLOT[kind]] = 1.0
        return Data(x=torch.cat([onehot, data.x[:, 1:]], dim=1), edge_index=data.edge_index,
                    num_nodes=data.num_nodes)

    @staticmethod
    def collate(items: list[Data]) -> Batch:
        """Graphs -> one disjoint-union ``Batch`` with its ``batch`` vector (N,)."""
        return collate_graphs(items)

    def forward(self, batch: Batch) -> Tensor:
        """PyG batch -> (B, out_dim)."""
        x = batch.x
        h = x.new_zeros(x.shape[0], self.hidden)
        c = x.new_zeros(x.shape[0], self.hidden)
        for cell in self.cells:
            h, c = cell(x, h, c, batch.edge_index)
        return self.readout(global_mean_pool(h, batch.batch, size=batch.num_graphs))
