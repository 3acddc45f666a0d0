"""``ablate eval method=grad env=linear split=val n_specs=64 iterations=50``: evaluate a
classical method (nothing to train) on a dataset's specifications, written like a trained
run's evaluation: ``config.yaml``, ``results<tag>.json`` and ``eval<tag>.csv`` in
``$ABLATE_HOME/runs/<method>-<env>-s<seed>`` (or ``run.dir``)."""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

from omegaconf import OmegaConf

import envs
from ablate.config import ConfigError, apply_overrides, compose
from ablate.data import generate
from ablate.data.module import load_dataset
from ablate.evaluate import eval_specs, evaluate, summarize, write_results
from ablate.methods.base import METHODS

log = logging.getLogger(__name__)
RUN_KEYS = ("env", "seed")
RUN_PREFIXES = ("data.", "run.")


def split_overrides(overrides: list[str]) -> tuple[list[str], list[str], list[str]]:
    """``key=value`` items -> (run config overrides, eval overrides, method settings)."""
    run, evals, rest = [], [], []
    eval_keys = {*compose([]).eval, "split"}
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"expected key=value, got {item!r}")
        key = item.split("=", 1)[0]
        if key in RUN_KEYS or key.startswith(RUN_PREFIXES):
            run.append(item)
        elif key in eval_keys:
            evals.append(item)
        else:
            rest.append(item)
    return run, evals, rest


def evaluate_method(name: str, overrides: list[str], tag: str = "") -> tuple[Path, dict]:
    """Evaluate the classical method ``name``; returns its folder and per-split summary."""
    from ablate.fit import compose_eval, dataset_root

    if name not in METHODS or name == "learned":
        choices = sorted(set(METHODS) - {"learned"})
        raise ConfigError(f"unknown method {name!r}; choose one of {choices} (or run=<a trained run folder>)")
    cls = METHODS[name]
    run, evals, rest = split_overrides(overrides)
    cfg = compose_eval(compose(run), evals)
    env = envs.make(cfg.env.name)
    settings = apply_overrides(cls.defaults(env), rest)
    method = cls(env, settings)
    folder = Path(cfg.run.dir) if cfg.run.dir else generate.ablate_home() / "runs" / f"{name}-{cfg.env.name}-s{cfg.seed}"
    folder.mkdir(parents=True, exist_ok=True)
    root = dataset_root(cfg)
    record = {"method": {"name": name, **dataclasses.asdict(settings)}, "env": {"name": cfg.env.name},
              "data": {"path": str(root)}, "seed": cfg.seed, "eval": OmegaConf.to_container(cfg.eval)}
    OmegaConf.save(OmegaConf.create(record), folder / "config.yaml")
    _, specs, demos = load_dataset(root)
    items = [it for split in cfg.eval.splits for it in eval_specs(specs, demos, split, cfg.eval.n_specs)]
    rows = evaluate(method, env, items, cfg.eval.ood, cfg.seed)
    summary = summarize(rows)
    write_results(folder, rows, summary, {**OmegaConf.to_container(cfg.eval), "method": record["method"]}, tag)
    return folder, summary
