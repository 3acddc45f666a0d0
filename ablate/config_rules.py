"""The values each run-config key allows, checked right after composing, before any work.

A rule is ``(test, allowed)``: ``test(value)`` says whether the value is allowed, ``allowed``
says what is, in the error (``trainer.max_epochs=0: must be >= 1``). Group keys (``encoder.*``,
``backbone.*``) apply to whichever member has them. Types are checked before, by
:func:`ablate.config.compose` against the defaults.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Callable

import torch
from omegaconf import DictConfig, ListConfig, OmegaConf

from backbones.unet import GROUPS as UNET_GROUPS

Rule = tuple[Callable[[Any], bool], str]

PRECISIONS = ("auto", "32-true", "32", "bf16-mixed", "bf16-true", "bf16", "16-mixed", "16-true", "16",
              "64-true", "64", "transformer-engine")
ACCELERATORS = ("auto", "cpu", "gpu", "cuda", "mps")
MAX_TIME = re.compile(r"\d{1,2}:\d{1,2}:\d{1,2}:\d{1,2}")
CHECKPOINT = re.compile(r"last|best|epoch-\d{4,}")
# the registered encoders, by their config files (config name = registry key), without importing them
ENCODER_NAMES = tuple(sorted(p.stem for p in (Path(__file__).parent / "configs" / "encoder").glob("*.yaml")))


def at_least(low: int) -> Rule:
    return (lambda v: v >= low), f">= {low}"


def positive() -> Rule:
    return (lambda v: math.isfinite(v) and v > 0), "a finite number > 0"


def non_negative() -> Rule:
    return (lambda v: math.isfinite(v) and v >= 0), "a finite number >= 0"


def one_of(*choices: str) -> Rule:
    return (lambda v: v in choices), "one of " + ", ".join(choices)


def _splits(value) -> bool:
    return isinstance(value, (list, ListConfig)) and 0 < len(value) == len(set(value)) and set(value) <= {"train", "val"}


COUNT = at_least(1)
SEED_MAX = 2**32 - 1  # numpy's and Lightning's seeds are 32-bit
SAMPLES_MAX = 2**20  # plans per specification; more than 4,096 are drawn and scored in pieces (ablate/methods/learned.py)


def between(low: int, high: int) -> Rule:
    return (lambda v: low <= v <= high), f"an integer from {low} to {high:,}"


SEED = between(0, SEED_MAX)
DEVICE: Rule = ((lambda v: v in ("auto", "cpu") or (v == "cuda" and torch.cuda.is_available())),
                "auto or cpu, or cuda where torch sees a CUDA device (torch.cuda.is_available())")
RULES: dict[str, Rule] = {
    "seed": SEED,
    "data.n_specs": COUNT, "data.demos_per_spec": COUNT, "data.seed": SEED, "data.workers": COUNT,
    "model.dim": COUNT, "model.x0_dim": COUNT,
    "optim.lr": positive(), "optim.final_lr": positive(),
    "optim.decay_fraction": ((lambda v: 0 < v <= 1), "in (0, 1]"),
    "trainer.max_epochs": COUNT, "trainer.batch_size": COUNT,
    "trainer.max_time": ((lambda v: v is None or bool(MAX_TIME.fullmatch(str(v)))), "DD:HH:MM:SS (or null)"),
    "trainer.accelerator": one_of(*ACCELERATORS),
    "trainer.devices": ((lambda v: v >= 1 or v == -1), ">= 1 (or -1: every device)"),
    "trainer.precision": one_of(*PRECISIONS),
    "trainer.num_workers": at_least(0), "trainer.val_every_n_epochs": COUNT, "trainer.log_every_n_steps": COUNT,
    "trainer.snapshot_every_n_epochs": at_least(0),
    "eval.n_specs": COUNT, "eval.samples": between(1, SAMPLES_MAX), "eval.ode_steps": COUNT, "eval.ood": at_least(0),
    "eval.refine_steps": at_least(0), "eval.refine_keep": COUNT, "eval.refine_lr": positive(),
    "eval.refine_stop_rho": ((lambda v: v is None or math.isfinite(v)), "a finite number (or null)"),
    "eval.refine_check_every": COUNT, "eval.precision": one_of("auto", "bf16", "fp32"), "eval.specs": one_of("solved", "all"),
    "eval.splits": (_splits, "a non-empty list of distinct splits from train, val"),
    "data.device": DEVICE,
    "data.augment_k": at_least(0), "data.augment_variants": COUNT,
    "eval.device": DEVICE,
    "eval.checkpoint": ((lambda v: isinstance(v, str) and bool(CHECKPOINT.fullmatch(v))),
                        "last, best or epoch-NNNN (a snapshot's name in checkpoints/)"),
    "logger.wandb": one_of("online", "offline", "disabled"),
    "encoder.hidden": COUNT, "encoder.out_dim": COUNT, "encoder.layers": COUNT, "encoder.heads": COUNT,
    "encoder.ffn": COUNT, "encoder.max_len": COUNT, "encoder.attention": one_of("eager", "sdpa"),
    "encoder.dropout": ((lambda v: 0 <= v < 1), "in [0, 1)"),
    "encoder.freeze": ((lambda v: isinstance(v, bool)), "true or false"),
    "encoder.finetune_layers": ((lambda v: v is None or (not isinstance(v, bool) and isinstance(v, int) and v >= 1)),
                                "null (all of the LM) or the number of its last layers to train, >= 1"),
    "encoder.text": one_of("plain", "spelled"),
    "backbone.train_steps": COUNT, "backbone.steps": COUNT, "backbone.clip": positive(),
    "backbone.guide_steps": at_least(0), "backbone.guide_iters": at_least(0), "backbone.guide_lr": positive(),
    "backbone.guide_scale": non_negative(), "backbone.margin": non_negative(), "backbone.tau": positive(),
    "backbone.score_encoder": one_of(*ENCODER_NAMES),
    "backbone.score_hidden": COUNT, "backbone.score_layers": COUNT, "backbone.score_clip": positive(),
    "backbone.noise_max": non_negative(), "backbone.score_weight": non_negative(),
    "backbone.score_margin": non_negative(),
    "model.knots": ((lambda v: not isinstance(v, bool) and isinstance(v, int) and (v == 0 or v >= 2)),
                    "0 (off) or the number of knots, >= 2"),
    "model.knot_interpolation": one_of("linear", "cubic"),
    "encoder.readout": one_of("linear", "mean"), "encoder.last_activation": one_of("relu", "none"),
    "model.attention": ((lambda v: isinstance(v, bool)), "true or false"),
    "model.states_only": ((lambda v: isinstance(v, bool)), "true or false"),
    "trainer.spec_batches": ((lambda v: isinstance(v, bool)), "true or false"),
    "model.channel_weights": ((lambda v: v is None or (isinstance(v, (list, ListConfig)) and len(v) > 0 and all(
        not isinstance(w, bool) and isinstance(w, (int, float)) and math.isfinite(w) and w >= 0 for w in v)
        and sum(v) > 0)), "null or a non-empty list of finite weights >= 0, not all 0"),
}

RULES.update({  # the evaluation and data keys of the paper's protocol (issue 41)
    "eval.shuffle_operands": ((lambda v: isinstance(v, bool)), "true or false"),
    "eval.rank": one_of("robustness", "feasible"),
    "eval.formula_seed": at_least(0),
    "eval.paper_tau": ((lambda v: v is None or (math.isfinite(v) and v > 0)),
                       "a finite number > 0 (or null: the reference's per env)"),
    "data.template_ratios": ((lambda v: len(v) == 4 and sum(v) > 0 and all(math.isfinite(x) and x >= 0 for x in v)),
                             "4 numbers >= 0, not all 0 (shares of single, multi, sequential, partial)"),
    "data.sequential_windows": one_of("budgeted", "reference"),
})


def first_line(exc: BaseException) -> str:
    """An exception's message as one line (its type's name where it has none)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def shown(value) -> str:
    """A value as an error quotes it: as typed where printable, else escaped (one line)."""
    text = str(value)
    return text if text.isprintable() else repr(text)


class ConfigValueError(ValueError):
    """A config value of the right type outside what its key allows."""


def check(cfg: DictConfig, prefix: str = "") -> None:
    """Raise :class:`ConfigValueError` for the first key (under ``prefix``) whose value its
    rule refuses, naming the key, the value in use and what is allowed."""
    for key, (test, allowed) in RULES.items():
        if not key.startswith(prefix):
            continue
        value = OmegaConf.select(cfg, key, default="<absent>")
        if isinstance(value, str) and value == "<absent>":
            continue
        plain = OmegaConf.to_container(value) if isinstance(value, (DictConfig, ListConfig)) else value
        try:
            allowed_value = bool(test(value))
        except (TypeError, ValueError):  # e.g. a string where a number is wanted (a key with a null default)
            allowed_value = False
        if not allowed_value:
            raise ConfigValueError(f"{key}={shown(plain)}: must be {allowed}")
    if not prefix and cfg.model.net == "unet" and cfg.model.dim % UNET_GROUPS:
        raise ConfigValueError(f"model.dim={cfg.model.dim}: the U-Net (model.net=unet) needs a multiple of "
                               f"{UNET_GROUPS} (its GroupNorm groups); or use model.net=mlp")
    if not prefix and OmegaConf.select(cfg, "model.attention") and cfg.model.net != "unet":
        raise ConfigValueError(f"model.attention=true: only the U-Net has attention (model.net={cfg.model.net}); "
                               "use model.net=unet or model.attention=false")
    if not prefix and OmegaConf.select(cfg, "model.states_only"):
        _check_states_only(cfg)
    if prefix in ("", "eval.") and OmegaConf.select(cfg, "eval.rank") == "feasible":
        _check_feasible_rank(cfg)
    if not prefix and cfg.run.resume and cfg.run.overwrite:
        raise ConfigValueError("run.resume=true and run.overwrite=true: choose one (continue the run, or delete it)")
    finetune = OmegaConf.select(cfg, "encoder.finetune_layers")
    if not prefix and finetune is not None and OmegaConf.select(cfg, "encoder.freeze"):
        raise ConfigValueError(f"encoder.finetune_layers={finetune}: needs encoder.freeze=false "
                               "(with freeze=true nothing of the LM trains)")
    heads = OmegaConf.select(cfg, "encoder.heads")
    if not prefix and heads and cfg.encoder.hidden % heads:
        raise ConfigValueError(f"encoder.hidden={cfg.encoder.hidden}: must be a multiple of "
                               f"encoder.heads={heads}")


def _check_feasible_rank(cfg) -> None:
    """``eval.rank=feasible`` orders plans by their positions inside walls: the mazes' only."""
    import envs
    from envs.maze_specs import MazeEnv

    env = envs.ENVS.get(cfg.env.name)
    if env is not None and not issubclass(env, MazeEnv):
        raise ConfigValueError(f"eval.rank=feasible: env {cfg.env.name} has no walls to keep plans out of "
                               "(its obstacles are in the specification, which robustness already scores); "
                               "only the mazes (pointmaze, antmaze) take it")


def _check_states_only(cfg) -> None:
    """``model.states_only=true`` needs an env that executes plans by tracking their states
    (the simulated mazes) and a backbone that does not guide through the planned controls."""
    import backbones
    import envs

    env = envs.ENVS[cfg.env.name] if cfg.env.name in envs.ENVS else None
    if env is not None and not env.simulated:
        raise ConfigValueError(f"model.states_only=true: env {cfg.env.name} scores the rollout of the planned "
                               "controls; only the simulated mazes (pointmaze, antmaze) track planned positions")
    backbone = backbones.BACKBONES[cfg.backbone.name] if cfg.backbone.name in backbones.BACKBONES else None
    if backbone is not None and backbone.guided:
        raise ConfigValueError(f"model.states_only=true: backbone {cfg.backbone.name} guides through the planned "
                               "controls; use flow or ddpm")
