"""Goal-only encoder: the scene's objects as a set, no temporal or logical structure.

For the goal-conditioned baselines (CTG, LTLDoG), which see where the goals and obstacles are
but not the formula. Each distinct atom becomes a row ``[x, y, z, size, is_obstacle]`` (z = -1
for 2-D atoms; an obstacle is an atom that only appears under negation, as in
:func:`ablate.stl.polarity.atom_polarity`); a DeepSets network encodes the set.
"""

from __future__ import annotations

from itertools import pairwise

import torch
from torch import Tensor, nn

from ablate.stl import Formula
from ablate.stl.polarity import atom_polarity
from encoders.base import Encoder, register

OBJECT_DIM = 5


def objects(formula: Formula) -> Tensor:
    """The distinct atoms of ``formula`` in first-appearance order: (K, 5) float32, K >= 0."""
    rows = []
    for atom, obstacle in atom_polarity(formula).items():
        x, y, *z = atom.center
        rows.append([x, y, z[0] if z else -1.0, atom.size, float(obstacle)])
    return torch.tensor(rows, dtype=torch.float32).reshape(-1, OBJECT_DIM)


@register
class GoalEncoder(Encoder):
    """DeepSets: per-object MLP (5 -> hidden, ``layers`` Linear+ReLU), mean and max over the
    set, then Linear(2 hidden, out_dim). A formula without atoms gets a learned embedding in
    place of the pooled (2 hidden,) vector.

    Batch: objects (B, K_max, 5) zero-padded and counts (B,) -> (B, out_dim)."""

    name = "goal"

    def __init__(self, hidden: int = 256, out_dim: int = 256, layers: int = 2) -> None:
        super().__init__()
        self.out_dim = out_dim
        dims = [OBJECT_DIM] + [hidden] * layers
        self.phi = nn.Sequential(*(m for a, b in pairwise(dims)
                                   for m in (nn.Linear(a, b), nn.ReLU())))
        self.empty = nn.Parameter(torch.zeros(2 * hidden))
        self.readout = nn.Linear(2 * hidden, out_dim)

    @staticmethod
    def featurize(formula: Formula) -> Tensor:
        """Formula -> object rows (K, 5): x, y, z (-1 in 2-D), size, is_obstacle (0/1)."""
        return objects(formula)

    @staticmethod
    def collate(items: list[Tensor]) -> tuple[Tensor, Tensor]:
        """Object sets (K_i, 5) -> zero-padded (B, max(1, K_max), 5) and counts (B,)."""
        counts = torch.tensor([len(rows) for rows in items])
        out = torch.zeros(len(items), max([1, *map(len, items)]), OBJECT_DIM)
        for b, rows in enumerate(items):
            out[b, : len(rows)] = rows
        return out, counts

    def forward(self, batch: tuple[Tensor, Tensor]) -> Tensor:
        """(objects (B, K, 5), counts (B,)) -> (B, out_dim)."""
        rows, counts = batch
        counts = counts.to(rows.device)
        mask = (torch.arange(rows.shape[1], device=rows.device) < counts[:, None])[..., None]
        phi = self.phi(rows)  # (B, K, H)
        mean = (phi * mask).sum(1) / counts.clamp(min=1)[:, None].to(phi.dtype)
        peak = phi.masked_fill(~mask, float("-inf")).amax(1)
        pooled = torch.cat([mean, peak], dim=-1)  # (B, 2H)
        pooled = torch.where(counts[:, None] > 0, pooled, self.empty.expand_as(pooled))
        return self.readout(pooled)
