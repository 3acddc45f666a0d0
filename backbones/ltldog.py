"""LTLDoG (Feng et al. 2024, as adapted in TeLoGraF appendix C.4, here for STL): a goal-conditioned
flow model (trained exactly like ``flow``) plus a learned score predictor of the formula's
robustness, whose gradient guides the last ``guide_steps`` Euler steps towards
``score >= score_margin``. Train it with ``encoder=goal``.

The score predictor reads only standardised rows (B, T, C): its own formula encoder (handed in
as ``score_encoder``, by default a GCN: ``backbone.score_encoder`` in the config) and a small
1-D conv net of the rows, joined by an MLP. It is trained, through :meth:`LTLDoG.auxiliary_loss`,
by MSE against the exact robustness (clipped to ``[-score_clip, score_clip]``) of the rows'
states 1..T (x0 is not in the rows, so it is not scored) as the env's ``positions`` reads them,
for the demonstrations and for noised copies ``rows + sigma * randn``, ``sigma ~ U(0, noise_max)``
per sample.

This module imports no encoder: the planner's factory (:func:`ablate.fit.build_planner`) builds
the score encoder and hands it in with the env's ``positions``. The score encoder is anything
with the encoders' interface (:class:`encoders.base.Encoder`): static ``featurize`` and
``collate``, ``to_device``, ``forward`` -> (B, out_dim) and ``out_dim``.
"""

from __future__ import annotations

from typing import Any, Callable, ClassVar

import torch
from torch import Tensor, nn

from ablate.stl import Formula, batch_robustness, parse
from backbones import register
from backbones.flow import FlowMatching
from backbones.guidance import gradient_guide

Positions = Callable[[Tensor], Tensor]  # an env's positions: states (..., L, n) -> (..., L, d)


class ScoreNet(nn.Module):
    """Formula embeddings (B, h) of the score encoder and conv embedding of the rows (B, h) ->
    MLP -> (B,). ``encoder`` (its ``out_dim`` must be ``hidden``) is kept as ``gnn``, the name
    of the GCN it replaced, so that state dicts keep their keys (``scorer.gnn.*``); None builds
    the rest, and formulas cannot be scored."""

    def __init__(self, channels: int, horizon: int, encoder: nn.Module | None, hidden: int = 64) -> None:
        super().__init__()
        if encoder is not None and encoder.out_dim != hidden:
            raise ValueError(f"ltldog: the score encoder's out_dim ({encoder.out_dim}) must be score_hidden ({hidden})")
        self.gnn = encoder
        convs, width = [], channels
        for _ in range(3):  # each halves the time axis
            convs += [nn.Conv1d(width, hidden, 5, stride=2, padding=2), nn.Mish()]
            width = hidden
        length = horizon
        for _ in range(3):
            length = (length - 1) // 2 + 1
        self.traj = nn.Sequential(*convs, nn.Flatten(), nn.Linear(hidden * length, hidden))
        self.head = nn.Sequential(nn.Linear(3 * hidden, hidden), nn.Mish(), nn.Linear(hidden, hidden),
                                  nn.Mish(), nn.Linear(hidden, 1))

    def forward(self, g: Tensor, rows: Tensor) -> Tensor:
        """Formula embeddings g: (B, h), rows: (B, T, C) -> score (B,)."""
        h = self.traj(rows.transpose(1, 2))
        return self.head(torch.cat([g, h, g * h], dim=-1))[:, 0]


@register
class LTLDoG(FlowMatching):
    """Flow matching (trained exactly like ``flow``) with a learned-score guide at sampling."""

    name: ClassVar[str] = "ltldog"
    guided: ClassVar[bool] = True

    def __init__(self, channels: int = 4, horizon: int = 64, cond_dim: int = 288, dim: int = 32,
                 train_steps: int = 100, guide_steps: int = 10, guide_iters: int = 3, guide_lr: float = 0.1,
                 guide_scale: float = 1.0, score_hidden: int = 64, score_clip: float = 1.0,
                 noise_max: float = 1.0, score_weight: float = 1.0, score_margin: float = 0.05,
                 net: str = "unet", score_encoder: nn.Module | None = None,
                 positions: Positions | None = None, attention: bool = False) -> None:
        super().__init__(channels, horizon, cond_dim, dim, train_steps, net, attention)
        self.guide_steps, self.guide_iters, self.guide_lr = guide_steps, guide_iters, guide_lr
        self.guide_scale, self.score_margin = guide_scale, score_margin
        self.score_clip, self.noise_max, self.score_weight = score_clip, noise_max, score_weight
        self.scorer = ScoreNet(channels, horizon, score_encoder, score_hidden)
        self.positions = positions  # what the labels score (a plain attribute: no state)
        self._parsed: dict[str, Formula] = {}  # STL text -> formula
        self._features: dict[str, Any] = {}  # str(formula) -> the score encoder's features

    # -- the score predictor

    def formula(self, text: str) -> Formula:
        """Parsed once per string."""
        if text not in self._parsed:
            self._parsed[text] = parse(text)
        return self._parsed[text]

    def _needs(self, what: str) -> None:
        if getattr(self, what) is None:
            raise ValueError(f"ltldog: no {what}; the score predictor needs one (build the backbone with "
                             "score_encoder= and positions=, as ablate.fit.build_planner does)")

    @property
    def score_encoder(self) -> nn.Module | None:
        """The score predictor's formula encoder."""
        return self.scorer.gnn

    def embed(self, formulas: list[Formula]) -> Tensor:
        """Formulas -> score-encoder embeddings (F, h), through the encoder's own ``featurize``
        and ``collate``; each distinct formula is featurised once (cached by its string) and
        embedded once per call."""
        self._needs("score_encoder")
        encoder = self.score_encoder
        keys = [str(f) for f in formulas]
        for key, f in zip(keys, formulas):
            if key not in self._features:
                self._features[key] = type(encoder).featurize(f)
        distinct = list(dict.fromkeys(keys))
        batch = encoder.to_device(type(encoder).collate([self._features[k] for k in distinct]))
        where = {k: i for i, k in enumerate(distinct)}
        index = torch.tensor([where[k] for k in keys], device=next(self.scorer.parameters()).device)
        return encoder(batch)[index]

    def score(self, formulas: list[Formula], rows: Tensor) -> Tensor:
        """Predicted clipped robustness of rows (B, T, C) under formulas (B of them, or one for
        all rows) -> (B,); differentiable in rows."""
        g = self.embed(formulas)
        return self.scorer(g.expand(len(rows), -1), rows)

    @torch.no_grad()
    def labels(self, rows: Tensor, formulas: list[Formula], planner) -> Tensor:
        """Exact robustness of the rows' states 1..T (world units), clipped: rows (B, T, C),
        one formula per row -> (B,). The predicates read ``positions(states)``, the env's."""
        self._needs("positions")
        states = planner.normalizer.decode("states", rows[..., planner.control_dim:])
        rho = batch_robustness(formulas, self.positions(states)[:, None])[:, 0]
        return rho.clamp(-self.score_clip, self.score_clip)

    def auxiliary_loss(self, rows: Tensor, formulas: list[str], planner) -> Tensor:
        """score_weight * MSE of the score against the labels, over the demonstrations rows
        (B, T, C) and noised copies of them. Random draws, in this order:
        sigma = noise_max * rand(B), then noise = randn_like(rows)."""
        parsed = [self.formula(text) for text in formulas]
        sigma = self.noise_max * torch.rand(len(rows), device=rows.device)
        noised = rows + sigma[:, None, None] * torch.randn_like(rows)
        both, parsed = torch.cat([rows.detach(), noised.detach()]), parsed + parsed
        target = self.labels(both, parsed, planner)
        return self.score_weight * (self.score(parsed, both) - target).square().mean()

    # -- sampling

    def guide(self, formula: Formula, env, x0: Tensor, planner, steps: int):
        """The guide for one formula: gradient steps on relu(score_margin - score(rows)); the
        formula's embedding is computed once here. ``env`` and ``x0`` are unused (the score
        predictor reads only the rows)."""
        with torch.no_grad():
            g = self.embed([formula])

        def cost(rows: Tensor) -> Tensor:  # (B, T, C) standardised -> (B,)
            return torch.relu(self.score_margin - self.scorer(g.expand(len(rows), -1), rows))

        return gradient_guide(cost, self.guide_steps, self.guide_iters, self.guide_lr, self.guide_scale)
