"""Knot planning (``model.knots=K``, issue #44; a declared deviation from the paper): the
backbone generates K knots of the trajectory's rows and they are interpolated, linearly or by a
natural cubic spline, to the horizon's T rows, which the env then executes as any plan (on the
mazes, tracked by the env's controller).

Both ways are linear maps of the knots: rows = W knots, W: (T, K), with knot j at row
``j (T - 1) / (K - 1)`` (the first and last rows are knots). Training regresses the knots that
interpolate a demonstration best in least squares, ``pinv(W) rows``. W's rows sum to 1 (both
interpolations reproduce constants), so interpolating standardised rows is the same as
standardising interpolated ones.

Not registered by name: :func:`ablate.factory.build_planner` wraps the configured backbone, built
for horizon K, in :class:`Knots`. Guided backbones are refused there (their guides act on the
T rows, the sampler's state is the K knots).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import torch
from scipy.interpolate import CubicSpline
from torch import Tensor

from backbones import Backbone, Guide

INTERPOLATIONS = ("linear", "cubic")


def knot_times(horizon: int, knots: int) -> np.ndarray:
    """Where the K knots sit among the T rows: (K,) row indices, 0 first and T - 1 last."""
    return np.linspace(0.0, horizon - 1, knots)


def interpolation_matrix(horizon: int, knots: int, kind: str = "linear") -> Tensor:
    """W (T, K), float32: rows (T, C) = W @ knots (K, C), by ``kind`` (linear | cubic: a
    natural cubic spline). Needs 2 <= K <= T."""
    if kind not in INTERPOLATIONS:
        raise ValueError(f"model.knot_interpolation={kind}: must be one of {', '.join(INTERPOLATIONS)}")
    if not 2 <= knots <= horizon:
        raise ValueError(f"model.knots={knots}: must be 0 (off) or from 2 to the horizon, {horizon}")
    times, rows = knot_times(horizon, knots), np.arange(horizon, dtype=np.float64)
    identity = np.eye(knots)
    if kind == "linear":
        w = np.stack([np.interp(rows, times, identity[j]) for j in range(knots)], axis=1)
    else:
        w = CubicSpline(times, identity, bc_type="natural")(rows)
    return torch.as_tensor(w, dtype=torch.float32)


class Knots(Backbone):
    """``inner`` (a backbone built for horizon K) generating K knots of T-row trajectories.

    loss(x1 (B, T, C), cond) is the inner loss on the least-squares knots (B, K, C);
    sample(cond, steps) -> (B, T, C), the interpolated knots."""

    name: ClassVar[str] = "knots"

    def __init__(self, inner: Backbone, horizon: int, knots: int, kind: str = "linear") -> None:
        super().__init__()
        if inner.guided:
            raise ValueError(f"model.knots={knots}: needs an unguided backbone (flow, ddpm), not {inner.name!r}")
        self.inner, self.horizon, self.knots, self.kind = inner, horizon, knots, kind
        w = interpolation_matrix(horizon, knots, kind)
        self.register_buffer("weights", w, persistent=False)  # (T, K), rebuilt from the config
        self.register_buffer("fit", torch.linalg.pinv(w.double()).float(), persistent=False)  # (K, T)

    def to_knots(self, rows: Tensor) -> Tensor:
        """The least-squares knots of rows (B, T, C) -> (B, K, C)."""
        return torch.einsum("kt,btc->bkc", self.fit.to(rows.dtype), rows)

    def interpolate(self, knots: Tensor) -> Tensor:
        """Knots (B, K, C) -> rows (B, T, C)."""
        return torch.einsum("tk,bkc->btc", self.weights.to(knots.dtype), knots)

    def loss(self, x1: Tensor, cond: Tensor) -> Tensor:
        return self.inner.loss(self.to_knots(x1), cond)

    @torch.no_grad()
    def sample(self, cond: Tensor, steps: int, guide: Guide | None = None,
               generator: torch.Generator | None = None) -> Tensor:
        if guide is not None:
            raise ValueError("knot planning takes no guide")
        return self.interpolate(self.inner.sample(cond, steps=steps, generator=generator))

    def auxiliary_loss(self, rows: Tensor, formulas: list[str], planner) -> Tensor | None:
        return self.inner.auxiliary_loss(rows, formulas, planner)
