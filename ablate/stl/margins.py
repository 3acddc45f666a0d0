"""Signed margins of atoms (positive inside), many atoms of many formulas per operation.

circle/sphere: ``r - ||p - c||_2``; box/cube: ``side/2 - ||p - c||_inf``. 2-D atoms read the
first two coordinates, 3-D atoms the first three.
"""

from __future__ import annotations

import functools
from typing import Sequence

import torch
from torch import Tensor

from ablate.stl.formula import Atom, Box, Cube, Formula


class _Norm(torch.autograd.Function):
    """Euclidean norm over dim 1, with gradient 0 at the origin (the plain gradient is 0/0
    there, which a trajectory through a goal's center would hit). Squares and a square root:
    about 3x faster than ``torch.hypot`` on the CPU here."""

    @staticmethod
    def forward(ctx, diff: Tensor) -> Tensor:
        squares = diff[:, 0] * diff[:, 0]
        for k in range(1, diff.shape[1]):
            squares = torch.addcmul(squares, diff[:, k], diff[:, k])
        norm = squares.sqrt_()
        ctx.save_for_backward(norm, diff)
        return norm

    @staticmethod
    def backward(ctx, grad: Tensor):
        norm, diff = ctx.saved_tensors
        unit = (grad / norm).unsqueeze(1)  # inf or nan only where every offset is 0
        return (unit * diff).nan_to_num(nan=0.0)


def distinct_atoms(formula: Formula) -> list[Atom]:
    return list(dict.fromkeys(n for n in formula.walk() if isinstance(n, Atom)))


def atom_margins(
    formulas: Sequence[Formula], axes: Tensor, scale: float = 1.0
) -> list[dict[Atom, Tensor]]:
    """Margins of every distinct atom of each formula, times ``scale``.

    axes: (F, d, S, L) positions of formula i's trajectories, one plane per coordinate (F = 1:
    shared by all formulas). Returns, per formula, atom -> (S, L). Atoms of one shape are
    computed together, in a handful of tensor operations however many there are."""
    jobs = [(i, a) for i, f in enumerate(formulas) for a in distinct_atoms(f)]
    out: list[dict[Atom, Tensor]] = [{} for _ in formulas]
    for square in (False, True):
        for dim in (2, 3):
            group = [(i, a) for i, a in jobs if isinstance(a, (Box, Cube)) == square and a.dim == dim]
            if not group:
                continue
            if axes.shape[1] < dim:
                raise ValueError(f"{group[0][1].kind} needs {dim}-D positions, got d = {axes.shape[1]}")
            centers = axes.new_tensor([a.center for _, a in group])[:, :, None, None]  # (K, dim, 1, 1)
            base = axes[:, :dim] if axes.shape[0] == 1 else axes[[i for i, _ in group], :dim]
            diff = base - centers  # (K, dim, S, L)
            if square:
                dist, half = functools.reduce(torch.maximum, diff.abs().unbind(1)), 0.5
            else:
                dist, half = _Norm.apply(diff), 1.0
            margin = axes.new_tensor([half * a.size for _, a in group])[:, None, None] - dist
            margin = margin if scale == 1.0 else margin * scale
            for (i, a), m in zip(group, margin.unbind(0)):
                out[i][a] = m
    return out
