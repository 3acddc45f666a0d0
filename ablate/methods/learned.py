"""A trained run as a method: sample from the planner (guided, for the ``ctg`` and ``ltldog``
backbones), then optionally refine.

Refinement (``refine_steps > 0``; the paper's Limitations leave it as future work): the
``refine_keep`` samples whose rollouts score best are optimised for ``refine_steps`` Adam steps
on the solver's loss (smooth robustness through the dynamics, :func:`ablate.solver.optimize`),
starting from their own controls. The refined plans are returned beside the unrefined ones,
so refinement never lowers the best robustness. With ``refine_stop_rho`` set, refinement is
skipped when the best sample already has exact robustness >= refine_stop_rho, and stops once a
refined plan reaches it (checked every ``refine_check_every`` steps)."""

from __future__ import annotations

from dataclasses import dataclass, fields

import torch
from torch import Tensor

from ablate.methods.base import TRAINED, Method, Plans, register
from ablate.precision import sampling_dtype
from ablate.solver import SolverConfig, optimize_counted, stop_at
from ablate.stl import Formula, finite_or_lowest, robustness


@dataclass(frozen=True)
class LearnedConfig:
    """Sampling and refinement settings: the ``eval`` keys of the same names. No defaults of its
    own: :meth:`Learned.base_defaults` is the composed config's ``eval`` section."""

    samples: int
    ode_steps: int
    refine_steps: int
    refine_keep: int
    refine_lr: float
    refine_stop_rho: float | None  # stop refining at this exact robustness (None: never)
    refine_check_every: int
    precision: str  # sampling: auto | bf16 | fp32 (ablate.precision)

    @classmethod
    def from_eval(cls, section) -> "LearnedConfig":
        """The settings of an ``eval`` config section (a DictConfig or a mapping)."""
        return cls(**{f.name: section[f.name] for f in fields(cls)})


@register
class Learned(Method):
    name = TRAINED
    Config = LearnedConfig

    @classmethod
    def base_defaults(cls) -> LearnedConfig:
        """The ``eval`` defaults of the composed default config (``ablate/configs``)."""
        from ablate.config import compose

        return LearnedConfig.from_eval(compose([]).eval)

    def __init__(self, env, planner, config: LearnedConfig | None = None) -> None:
        self.env, self.planner, self.config = env, planner, config or self.defaults(env)
        self.device = planner.device
        self.dtype = sampling_dtype(self.config.precision, self.device)
        if self.config.refine_steps > 0 and env.simulated:
            raise ValueError(f"refinement optimises through differentiable dynamics, which the "
                             f"simulated env {env.name!r} does not have; set eval.refine_steps=0")

    def plan(self, formula: Formula, x0: Tensor, generator: torch.Generator, also_keep=None) -> Plans:
        """``samples`` plans; more than :data:`SAMPLE_CHUNK` are drawn in pieces of that size,
        and of each piece only the candidates are kept (:func:`candidates`), so memory stays
        bounded for any count and the best plan under every score is the one the whole set gives."""
        c, encoder = self.config, self.planner.encoder
        cond = encoder.to_device(encoder.collate([encoder.featurize(formula)]), self.device)
        x0 = x0.to(self.device, torch.float32)
        pieces = []
        for n in chunk_sizes(c.samples, SAMPLE_CHUNK):
            controls, predicted = self.planner.sample(cond, x0, n, c.ode_steps, generator=generator,
                                                      formula=formula, env=self.env, dtype=self.dtype)
            if n < c.samples:
                keep = candidates(self.env, formula, x0, controls, predicted, max(CHUNK_KEEP, c.refine_keep),
                                  also_keep)
                controls, predicted = controls[keep], predicted[keep]
            pieces.append((controls, predicted))
        controls, predicted = (torch.cat(part) for part in zip(*pieces))
        if c.refine_steps == 0:
            return Plans(controls, predicted)
        refined, states, steps = refine(self.env, formula, x0, controls, c)
        return Plans(torch.cat([controls, refined]), torch.cat([predicted, states]), solver_iterations=steps)


SAMPLE_CHUNK = 4096  # plans sampled and scored at once; more are drawn in pieces of this size
CHUNK_KEEP = 64      # of each piece, at least this many of the best-ranked plans are kept


def chunk_sizes(total: int, chunk: int) -> list[int]:
    """``total`` in pieces of at most ``chunk``: ``(10, 4)`` -> ``[4, 4, 2]``."""
    return [min(chunk, total - start) for start in range(0, total, chunk)]


def candidates(env, formula: Formula, x0: Tensor, controls: Tensor, predicted: Tensor, top: int,
               also_keep=None) -> Tensor:
    """Indices (ascending) of the plans of one piece (controls (k, T, m), predicted (k, T+1, n))
    that any later choice can want: the ``top`` best by the evaluation's ranking (exact
    robustness of the rollout, of the predicted states on simulated envs; NaN last), and those
    ``also_keep(controls, predicted)`` names (the evaluation's other scores' best). Kept in
    their order, so ties still go to the first drawn."""
    with torch.no_grad():
        planned = predicted if env.simulated else env.rollout(x0[None].expand(len(controls), -1), controls)
        rho = finite_or_lowest(robustness(formula, env.positions(planned)))
        keep = [rho.topk(min(top, len(rho))).indices, rho.argmax()[None]]  # argmax: the first of ties
        if also_keep is not None:
            keep.append(torch.as_tensor(also_keep(controls, predicted), dtype=torch.long, device=rho.device))
    return torch.unique(torch.cat(keep))  # sorted


def refine(env, formula: Formula, x0: Tensor, controls: Tensor,
           config: LearnedConfig) -> tuple[Tensor, Tensor, int]:
    """The best ``refine_keep`` of ``controls`` (K, T, m) after ``refine_steps`` gradient steps:
    refined controls (k, T, m), their rollouts (k, T+1, n), and the steps taken (fewer with
    the stop; 0 and no plans when the best sample already reaches ``refine_stop_rho``)."""
    x0s = x0[None].expand(len(controls), -1)
    with torch.no_grad():
        rho = robustness(formula, env.positions(env.rollout(x0s, controls)))
    keep = finite_or_lowest(rho).topk(min(config.refine_keep, len(controls))).indices  # NaN last
    if config.refine_stop_rho is not None and rho[keep[0]] >= config.refine_stop_rho:
        return controls[:0], env.rollout(x0s[:0], controls[:0]), 0  # nothing to refine
    limit = controls.new_tensor(env.control_limit)
    z0 = torch.atanh((env.clip_controls(controls[keep]) / limit).clamp(-0.995, 0.995))
    solver = SolverConfig(starts=1, inits=len(keep), iterations=config.refine_steps, lr=config.refine_lr,
                          **stop_at(config.refine_stop_rho, config.refine_check_every))
    z, steps = optimize_counted(env, [formula], x0s[keep][None], z0[None], solver)
    refined = env.squash(z)[0]
    with torch.no_grad():
        return refined, env.rollout(x0s[keep], refined), int(steps[0])
