"""Child-sum TreeLSTM over the syntax tree (Tai et al. 2015), hidden 256.

For node j with input x_j and children C(j) (h_tilde_j = sum over k in C(j) of h_k):

    i_j = sigmoid(W_i x_j + U_i h_tilde_j + b_i)      o_j, u_j alike (u with tanh)
    f_jk = sigmoid(W_f x_j + U_f h_k + b_f)          one forget gate per child k
    c_j = i_j * u_j + sum_k f_jk * c_k,              h_j = o_j * tanh(c_j)

Nodes of equal height depend only on lower nodes, so a whole batch of trees advances one height
per step: ``collate`` concatenates the trees and lists, per height, the nodes and the
(child, parent) edges into them; ``forward`` loops over heights only, never over nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from ablate.stl import Formula
from ablate.stl.encode import NODE_DIM, TreeEncoding, tree
from encoders.base import Encoder, register


@dataclass
class TreeBatch:
    """Trees numbered consecutively. x: (N, 8); levels[h] = (nodes (n_h,), child (E_h,),
    slot (E_h,)): the nodes of height h, and for each edge into them the child's index and the
    parent's position within ``nodes``; root: (B,) the index of each tree's root."""

    x: Tensor
    levels: tuple[tuple[Tensor, Tensor, Tensor], ...]
    root: Tensor

    def to(self, device: torch.device | str) -> TreeBatch:
        levels = tuple(tuple(t.to(device) for t in level) for level in self.levels)
        return TreeBatch(self.x.to(device), levels, self.root.to(device))


@register
class TreeLSTMEncoder(Encoder):
    """Child-sum TreeLSTM; the root's hidden state -> Linear(hidden, out_dim).

    Batch: a :class:`TreeBatch` -> (B, out_dim)."""

    name = "treelstm"

    def __init__(self, hidden: int = 256, out_dim: int = 256) -> None:
        super().__init__()
        self.hidden, self.out_dim = hidden, out_dim
        self.iou_x = nn.Linear(NODE_DIM, 3 * hidden)  # W_i, W_o, W_u and their biases
        self.iou_h = nn.Linear(hidden, 3 * hidden, bias=False)  # U_i, U_o, U_u
        self.f_x = nn.Linear(NODE_DIM, hidden)  # W_f, b_f
        self.f_h = nn.Linear(hidden, hidden, bias=False)  # U_f
        self.readout = nn.Linear(hidden, out_dim)

    @staticmethod
    def featurize(formula: Formula) -> TreeEncoding:
        """Formula -> :class:`TreeEncoding` (x (N, 8), parent (N,), height (N,))."""
        return tree(formula)

    @staticmethod
    def collate(items: list[TreeEncoding]) -> TreeBatch:
        """Concatenate trees with index offsets and precompute the per-height schedule."""
        sizes = torch.tensor([t.num_nodes for t in items])
        offset = torch.cumsum(sizes, 0) - sizes
        x = torch.cat([t.x for t in items])
        height = torch.cat([t.height for t in items])
        parent = torch.cat([torch.where(t.parent >= 0, t.parent + o, -1)
                            for t, o in zip(items, offset.tolist(), strict=True)])
        child = torch.nonzero(parent >= 0).squeeze(1)
        parent_of_child = parent[child]
        position = torch.empty_like(height)  # position of each node within its height's list
        levels = []
        for h in range(int(height.max()) + 1):
            nodes = torch.nonzero(height == h).squeeze(1)
            position[nodes] = torch.arange(len(nodes))
            into = height[parent_of_child] == h
            levels.append((nodes, child[into], position[parent_of_child[into]]))
        return TreeBatch(x, tuple(levels), offset + sizes - 1)

    def forward(self, batch: TreeBatch) -> Tensor:
        """Tree batch -> (B, out_dim): one batched cell update per height, leaves first."""
        n, hid = batch.x.shape[0], self.hidden
        iou_x, f_x = self.iou_x(batch.x), self.f_x(batch.x)  # (N, 3H), (N, H)
        h = batch.x.new_zeros(n, hid)
        c = batch.x.new_zeros(n, hid)
        for nodes, child, slot in batch.levels:
            h_sum = h.new_zeros(len(nodes), hid).index_add(0, slot, h[child])  # (n_h, H)
            i, o, u = (iou_x[nodes] + self.iou_h(h_sum)).chunk(3, dim=-1)
            f = torch.sigmoid(f_x[nodes[slot]] + self.f_h(h[child]))  # (E_h, H), per child
            fc = c.new_zeros(len(nodes), hid).index_add(0, slot, f * c[child])
            c_new = torch.sigmoid(i) * torch.tanh(u) + fc
            h_new = torch.sigmoid(o) * torch.tanh(c_new)
            h, c = h.index_copy(0, nodes, h_new), c.index_copy(0, nodes, c_new)
        return self.readout(h[batch.root])
