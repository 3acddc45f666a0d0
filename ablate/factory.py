"""The one place a resolved config becomes objects: the env, the dataset folder, the planner
(an encoder and a backbone composed), its data module, and the methods ``ablate eval`` runs.

Every command (``fit``, ``eval``, ``plan``, ``compare``, ``sweep``, the example scenes) builds
through these functions, so each default and each composition rule lives here once.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import TYPE_CHECKING

import torch
from omegaconf import DictConfig, OmegaConf

import envs
from ablate.config import CONFIG_DIR, apply_overrides, group_kwargs
from ablate.data import generate
from ablate.methods.base import METHODS, Method
from ablate.methods.learned import Learned, LearnedConfig
from ablate.solver import resolve_device

# The learned side (Lightning, PyG) is imported inside the functions that build it, so the
# classical methods and the data generator start in seconds (tests/test_startup.py).
if TYPE_CHECKING:
    from ablate.data.module import STLDataModule
    from ablate.planner import Planner


def build_env(cfg: DictConfig):
    """The env ``env.name`` names."""
    return envs.make(cfg.env.name)


def dataset_root(cfg: DictConfig) -> Path:
    """The configured dataset folder, generated first if these settings have none yet."""
    if cfg.data.path:
        return Path(cfg.data.path)
    return generate.run(generate.env_defaults(generate.DataConfig(
        env=cfg.env.name, n_specs=cfg.data.n_specs, demos_per_spec=cfg.data.demos_per_spec,
        seed=cfg.data.seed, workers=cfg.data.workers, device=OmegaConf.select(cfg, "data.device", default="auto"),
        **template_settings(cfg))), wait=True)  # sweep cells may share one dataset


def template_settings(cfg: DictConfig) -> dict:
    """``data.template_ratios`` and ``data.sequential_windows`` as dataset settings (a run made
    before them: uniform and budgeted, what its dataset had)."""
    ratios = OmegaConf.select(cfg, "data.template_ratios", default=None)
    return {"template_ratios": list(ratios) if ratios is not None else list(generate.UNIFORM),
            "sequential_windows": OmegaConf.select(cfg, "data.sequential_windows", default="budgeted")}


def build_planner(cfg: DictConfig, stats: dict) -> tuple[Planner, object]:
    """The planner a config describes (the one factory that composes an encoder, a backbone
    and an env's dimensions) and its env.

    Backbone keys added since a run was made get their group file's defaults (an old run's
    ``config.yaml`` builds the model its weights fit). A backbone with a ``score_encoder`` key
    (ltldog) gets that encoder built here, ``hidden`` = ``out_dim`` = ``score_hidden`` and
    ``layers`` = ``score_layers`` where the encoder takes layers, and the env's ``positions``.
    ``model.attention`` and ``model.channel_weights`` (keys an old run's config may lack: off)
    go to the backbone; the weights must be one per channel of the env's rows.
    ``model.states_only``: rows of the positions only (2 channels), completed by the env."""
    import backbones
    import encoders
    from ablate.data.module import Normalizer
    from ablate.planner import Planner

    env = build_env(cfg)
    encoder = encoders.make(cfg.encoder.name, **group_kwargs(cfg.encoder))
    defaults = OmegaConf.load(CONFIG_DIR / "backbone" / f"{cfg.backbone.name}.yaml")
    kwargs = group_kwargs(OmegaConf.merge(defaults, cfg.backbone))
    if "score_encoder" in kwargs:
        name, layers, width = kwargs.pop("score_encoder"), kwargs.pop("score_layers"), kwargs["score_hidden"]
        takes = inspect.signature(encoders.ENCODERS[name]).parameters if name in encoders.ENCODERS else {}
        sizes = {"hidden": width, "out_dim": width, **({"layers": layers} if "layers" in takes else {})}
        kwargs.update(score_encoder=encoders.make(name, **sizes), positions=env.positions)
    states_only = OmegaConf.select(cfg, "model.states_only", default=False)  # positions only (mazes)
    channels = 2 if states_only else env.state_dim + env.control_dim
    knots = OmegaConf.select(cfg, "model.knots", default=0)  # 0: the backbone generates all T rows
    backbone = backbones.make(
        cfg.backbone.name, channels=channels, horizon=knots or env.horizon, cond_dim=encoder.out_dim + cfg.model.x0_dim,
        dim=cfg.model.dim, net=cfg.model.net, attention=OmegaConf.select(cfg, "model.attention", default=False),
        **kwargs)
    weights = OmegaConf.select(cfg, "model.channel_weights", default=None)
    if weights is not None:
        if len(weights) != channels:
            rows = "x, y" if states_only else f"{env.control_dim} controls, then {env.state_dim} states"
            raise ValueError(f"model.channel_weights: {len(weights)} weights for the {channels} channels of env "
                             f"{cfg.env.name} (rows: {rows})")
        backbone.set_channel_weights(list(weights))
    if knots:
        from backbones.knots import Knots

        backbone = Knots(backbone, env.horizon, knots,
                         OmegaConf.select(cfg, "model.knot_interpolation", default="linear"))
    planner = Planner(encoder, backbone, Normalizer(stats), env.state_dim, env.control_dim,
                      x0_dim=cfg.model.x0_dim, lr=cfg.optim.lr, final_lr=cfg.optim.final_lr,
                      decay_fraction=cfg.optim.decay_fraction,
                      complete_states=env.states_from_positions if states_only else None)
    return planner, env


def data_module(cfg: DictConfig, root: Path, planner: Planner) -> STLDataModule:
    """Training batches of the dataset at ``root``, featurised by the planner's encoder."""
    from ablate.data.module import STLDataModule

    encoder = type(planner.encoder)
    return STLDataModule(root, batch_size=cfg.trainer.batch_size, featurize=encoder.featurize,
                         collate=encoder.collate, num_workers=cfg.trainer.num_workers,
                         augment_k=OmegaConf.select(cfg, "data.augment_k", default=0),
                         augment_variants=OmegaConf.select(cfg, "data.augment_variants", default=4),
                         augment_seed=cfg.seed,
                         spec_batches=OmegaConf.select(cfg, "trainer.spec_batches", default=False))


def eval_device(cfg: DictConfig) -> torch.device:
    """Where a run's planner evaluates and plans (and what ``precision: auto`` is chosen for):
    ``eval.device`` (cpu | cuda | auto). auto: CUDA where available, but the CPU for a run
    trained with ``trainer.accelerator`` cpu (or mps), as before the key existed. cuda on a
    machine without CUDA is refused in one line naming eval.device."""
    setting = OmegaConf.select(cfg, "eval.device", default="auto")
    if setting == "auto" and cfg.trainer.accelerator not in ("auto", "gpu", "cuda"):
        setting = "cpu"
    return resolve_device(setting, "eval.device")


def learned_config(section: DictConfig) -> LearnedConfig:
    """The sampling and refinement settings of an ``eval`` config section."""
    return LearnedConfig.from_eval(section)


def learned_method(cfg: DictConfig, planner: Planner, env) -> Learned:
    """A trained planner as the evaluation's method, with the ``eval`` section's settings."""
    return Learned(env, planner.eval(), learned_config(cfg.eval))


def classical_method(name: str, env, settings: list[str]) -> Method:
    """The classical method ``name`` (grad, grad_lite, cem) with its env's defaults and the
    ``key=value`` settings on top."""
    cls = METHODS[name]
    return cls(env, apply_overrides(cls.defaults(env), settings))
