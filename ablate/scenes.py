"""Example scenes: ``ablate eval run=DIR scenes=N`` plans the first ``N`` specifications of a
trained run's val split (``split=`` picks another) as the evaluation does, and writes what
``ablate report`` draws, so the report loads no model.

``scenes{tag}.json`` beside the run's results (``scenes.json`` without other overrides, else
the tag of the overrides, as ``results{tag}.json``)::

    run, env, seed, eval      the run folder, the env's name, the seed, the eval settings used
    planned_states            "rollout" (the controls rolled through the env's dynamics) or
                              "predicted" (simulated envs: the plans' own states)
    scenes: one per specification, in dataset order:
      spec, split, template, formula (STL text, after OOD copies), x0 (n,)
      planned (k, T + 1, n)   the k best plans' states (k = SHOW), best first, rounded to 1e-6
      planned_rho (k,)        exact robustness of each; planned_satisfied (k,): each > 0
      executed (T + 1, n)     simulated envs: the chosen plan run in the simulator (else null)
      executed_rho, executed_satisfied                                       (else null)
      best_rho, satisfied     the evaluation's score: the executed plan's (simulated envs),
                              else the best rollout's

Selection is :func:`ablate.evaluate.evaluate`'s: one generator seeded with the run's seed,
the best by :func:`ablate.stl.finite_or_lowest` (a NaN sample never wins), a simulated env's
plan chosen by its predicted states' robustness and then executed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from ablate.data.shards import write_json
from ablate.evaluate import EvalSpec, best_score, eval_formula, eval_items, formula_settings, rank_plans, result_tag
from ablate.stl.templates import TEMPLATES

SHOW = 4  # best trajectories kept per scene


def scenes_path(folder: Path, overrides: list[str]) -> Path:
    """``scenes.json``, or ``scenes{tag}.json`` for eval overrides (their results' tag)."""
    return Path(folder) / f"scenes{result_tag(overrides) if overrides else ''}.json"


def _states(t: torch.Tensor) -> list:
    return np.round(t.detach().cpu().double().numpy(), 6).tolist()


def plan_scenes(method, env, items: list[EvalSpec], ood: int = 0, seed: int = 0, show: int = SHOW,
                shuffle: bool = False, formula_seed: int = 0, rank: str = "robustness") -> list[dict]:
    """One scene (see the module's docstring) per item, planned by ``method``
    (:class:`ablate.methods.Method`) in ``env``, each formula the one the evaluation gives
    (:func:`ablate.evaluate.eval_formula`)."""
    device = method.device
    generator = torch.Generator(device=device).manual_seed(seed)
    out = []
    for item in items:
        formula = eval_formula(item, ood, shuffle, formula_seed)
        x0 = torch.as_tensor(item.x0, dtype=torch.float32, device=device)
        plans = method.plan(formula, x0, generator)
        ranked = rank_plans(formula, env, x0, plans.controls, plans.predicted, rank)  # as the evaluation ranks
        planned, rho, order = ranked.planned, ranked.rho, ranked.order[:show]
        scene = {"spec": item.index, "split": item.split, "template": TEMPLATES[item.template],
                 "formula": str(formula), "x0": np.asarray(item.x0, dtype=np.float64).tolist(),
                 "planned": _states(planned[order]), "planned_rho": rho[order].tolist(),
                 "planned_satisfied": (rho[order] > 0).tolist(),
                 "executed": None, "executed_rho": None, "executed_satisfied": None}
        best, executed = best_score(formula, env, x0, plans.controls, plans.predicted, ranked)
        if executed is not None:
            scene.update(executed=_states(executed), executed_rho=best, executed_satisfied=best > 0)
        scene.update(best_rho=best, satisfied=best > 0)
        out.append(scene)
    return out


def write_scenes(folder: Path, n: int, overrides: list[str] = (), show: int = SHOW) -> Path:
    """Plan ``n`` example scenes of the trained run in ``folder`` with its eval settings and
    ``overrides`` (``ablate eval`` keys; split defaults to val) and write them; returns the
    file. Nothing else of the run is touched (no results file is written)."""
    from ablate.data.shards import load_dataset
    from ablate.factory import dataset_root, learned_method
    from ablate.fit import load_run

    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"scenes must be a whole number >= 1, got {n!r}")
    folder = Path(folder)
    overrides = list(overrides)
    cfg, planner, env = load_run(folder, ["split=val", *overrides])  # a split= among the overrides wins
    items = eval_items(cfg.eval, *load_dataset(dataset_root(cfg)), n=n)[:n]
    if not items:
        raise ValueError(f"{dataset_root(cfg)}: no {'/'.join(cfg.eval.splits)} specification to plan "
                         f"(eval.specs={cfg.eval.specs}: {'any' if cfg.eval.specs == 'all' else 'one with a demonstration'})")
    method = learned_method(cfg, planner, env)
    variants = formula_settings(cfg.eval)
    scenes = plan_scenes(method, env, items, cfg.eval.ood, cfg.seed, show,
                         variants["shuffle"], variants["formula_seed"], variants["rank"])
    path = scenes_path(folder, overrides)
    write_json(path, {"run": str(folder.resolve()), "env": env.name, "seed": cfg.seed,
                      "eval": OmegaConf.to_container(cfg.eval), "overrides": overrides,
                      "planned_states": "predicted" if env.simulated else "rollout", "scenes": scenes})
    return path


def parse_count(text: str) -> int:
    """``scenes=N``'s value: a whole number >= 1, else a one-line ValueError."""
    try:
        n = int(text)
    except ValueError:
        raise ValueError(f"scenes must be a whole number >= 1 (e.g. scenes=8), got {text!r}") from None
    if n < 1:
        raise ValueError(f"scenes must be a whole number >= 1 (e.g. scenes=8), got {text!r}")
    return n
