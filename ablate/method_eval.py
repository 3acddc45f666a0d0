"""``ablate eval method=grad env=linear split=val n_specs=64 iterations=50``: evaluate a
classical method (nothing to train) on a dataset's specifications, written like a trained
run's evaluation: ``config.yaml``, ``results<tag>.json`` and ``eval<tag>.csv`` in
``$ABLATE_HOME/runs/<method>-<env>-s<seed>`` (or ``run.dir``).

The method runs on ``eval.device`` (``device=auto|cpu|cuda``, as for a trained run: auto is
CUDA where available). The classical methods make their tensors with torch's default device,
so they are evaluated under ``torch.device(device)`` (:func:`on_device`)."""

from __future__ import annotations

import contextlib
import dataclasses
import logging
from collections.abc import Iterator
from pathlib import Path

import torch
from omegaconf import OmegaConf

from ablate.config import ConfigError, compose
from ablate.data import generate
from ablate.data.shards import load_dataset
from ablate.evaluate import (eval_items, evaluate, formula_settings, progress_for, recorded_settings, summarize,
                             write_results)
from ablate.methods.base import classical
from ablate.results_check import refuse_nan_rows
from ablate.run_folder import RunFolderError, save_config

log = logging.getLogger(__name__)
# Keys that shape the run config, not the method: ``scale`` brings its preset's data size and
# evaluation protocol (``scale=study``: 256 specifications a split), as for a trained run.
RUN_KEYS = ("env", "seed", "scale")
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
    from ablate.config import compose_eval
    from ablate.factory import build_env, classical_method, dataset_root, eval_device

    if name not in classical():
        raise ConfigError(f"unknown method {name!r}; choose one of {classical()} (or run=<a trained run folder>)")
    run, evals, rest = split_overrides(overrides)
    cfg = compose_eval(compose(run), evals)
    device = eval_device(cfg)  # eval.device; cuda without CUDA is refused here, before any work
    env = build_env(cfg)
    method = classical_method(name, env, rest)
    settings = method.config
    folder = Path(cfg.run.dir) if cfg.run.dir else generate.ablate_home() / "runs" / f"{name}-{cfg.env.name}-s{cfg.seed}"
    refuse_other_method(folder, name, cfg.env.name)
    folder.mkdir(parents=True, exist_ok=True)
    root = dataset_root(cfg)
    record = {"method": {"name": name, **dataclasses.asdict(settings)}, "env": {"name": cfg.env.name},
              "data": {"path": str(root)}, "seed": cfg.seed, "eval": OmegaConf.to_container(cfg.eval)}
    save_config(folder, OmegaConf.create(record))
    items = eval_items(cfg.eval, *load_dataset(root))
    written = {**recorded_settings(OmegaConf.to_container(cfg.eval)), "method": record["method"]}
    resume = progress_for(folder, tag, written, method, items)  # a killed evaluation goes on
    with on_device(method, device):
        rows = evaluate(method, env, items, cfg.eval.ood, cfg.seed, resume=resume, **formula_settings(cfg.eval))
    refuse_nan_rows(rows, items, folder)
    summary = summarize(rows)
    write_results(folder, rows, summary, written, tag)
    resume.clear()
    return folder, summary


@contextlib.contextmanager
def on_device(method, device: torch.device | str) -> Iterator:
    """Run a classical method on ``device``: its ``device`` (where :func:`ablate.evaluate.evaluate`
    puts x0 and the generator, and what it synchronises) and, inside, torch's default device
    (where the method's own ``torch.zeros`` / ``torch.randn`` land)."""
    method.device = torch.device(device)
    with torch.device(method.device):
        yield method


def refuse_other_method(folder: Path, name: str, env: str) -> None:
    """A method's folder holds one method on one env (its evaluations under other settings
    sit beside each other as tagged results): refuse to mix in another method or a trained run."""
    saved = folder / "config.yaml"
    if not saved.exists():
        if any((folder / name).exists() for name in ("checkpoints", "logs", "results.json")):
            raise RunFolderError(f"run.dir={folder} holds a run without config.yaml; choose another run.dir")
        return
    old = OmegaConf.load(saved)
    held = (OmegaConf.select(old, "method.name"), OmegaConf.select(old, "env.name"))
    if held != (name, env):
        what = f"{held[0]} on {held[1]}" if held[0] else "a trained run"
        raise RunFolderError(f"run.dir={folder} holds {what}, not {name} on {env}; choose another run.dir")
