"""``ablate fit`` and ``ablate eval``: train one encoder x backbone pairing, then score it.

A run folder holds the resolved ``config.yaml``, ``git.txt`` (commit), ``stats.json``
(normalisation), ``logs/metrics.csv`` (Lightning CSVLogger), ``checkpoints/`` (last and
best by val loss), ``results.json`` and ``eval.csv``; wandb writes under ``wandb/``.
"""

from __future__ import annotations

import contextlib
import logging
import subprocess
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf, open_dict

from ablate import run_folder, threads
from ablate.checkpoint_io import AtomicCheckpointIO, remove_partials
from ablate.config import compose, compose_eval, model_name
from ablate.data import generate
from ablate.data.shards import load_dataset, read_json, write_json, write_text
from ablate.evaluate import (eval_items, evaluate, formula_settings, parameter_counts, progress_for, recorded_settings,
                             summarize, weights_digest, write_results)
from ablate.factory import (  # noqa: F401  (re-exported: where callers found them)
    build_planner, data_module, dataset_root, eval_device, learned_config, learned_method)
from ablate.planner import Planner
from ablate.precision import trainer_precision
from ablate.results_check import refuse_nan_rows
from ablate.progress import epoch_lines, on_terminal
from backbones.networks import compile_for_training

log = logging.getLogger(__name__)


def run_dir(cfg: DictConfig) -> Path:
    if cfg.run.dir:
        return Path(cfg.run.dir)
    name = f"{cfg.encoder.name}-{model_name(cfg.backbone.name, cfg.model.net)}-{cfg.env.name}-{cfg.scale}-s{cfg.seed}"
    return generate.ablate_home() / "runs" / name


def _git_commit() -> str:
    try:
        here = Path(__file__).parent
        return subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _loggers(cfg: DictConfig, folder: Path) -> list:
    from lightning.pytorch.loggers import WandbLogger

    loggers = [run_folder.csv_logger(folder)]
    if cfg.logger.wandb != "disabled":
        wandb = WandbLogger(save_dir=str(folder), mode=cfg.logger.wandb, project="ablate",
                            name=folder.name, config=OmegaConf.to_container(cfg))
        wandb._wandb_init.pop("anonymous", None)  # Lightning passes anonymous=None: wandb warns it has no effect
        loggers.append(wandb)
    return loggers


def fit(overrides: list[str]) -> Path | None:
    """Train as configured, evaluate, write the run folder; returns it.

    Every value is checked (compose), the folder claimed (:func:`ablate.run_folder.claim`:
    a used folder is refused unless resumed or overwritten), the data, the planner and the
    trainer built, all before the folder is written to. With ``trainer.devices`` > 1 (DDP),
    Lightning starts one more process per device, each running the same command: they train
    together, then only global rank 0 evaluates and returns the folder; the others return None."""
    import lightning as L

    cfg = compose(overrides)
    L.seed_everything(cfg.seed, workers=True)
    folder = run_dir(cfg)
    extra = run_folder.is_extra_process()  # rank 0 alone claims, locks and writes the folder
    with contextlib.nullcontext(folder) if extra else run_folder.writing(folder):
        return _fit_in(folder, cfg, extra)


def _fit_in(folder: Path, cfg: DictConfig, extra: bool) -> Path | None:
    """:func:`fit` once ``folder`` is this process's (locked): claim it, build everything, and
    only then delete an overwritten run's files, trim a resumed run's log and write."""
    import lightning as L

    claimed = run_folder.Claim() if extra else run_folder.claim(folder, cfg)
    last = folder / "checkpoints" / "last.ckpt"
    checkpoint = claimed.checkpoint
    if extra:
        checkpoint = run_folder.load_checkpoint(last) if cfg.run.resume and last.exists() else None
    root = dataset_root(cfg)
    manifest, _, _ = load_dataset(root)
    if manifest["settings"]["env"] != cfg.env.name:
        raise ValueError(f"{root} holds {manifest['settings']['env']} data, but env={cfg.env.name}")
    precision = trainer_precision(cfg.trainer.precision, eval_device(cfg))  # "auto" -> what this machine runs
    cfg = OmegaConf.merge(cfg, {"data": {"path": str(root)}, "trainer": {"precision": precision},
                                "run": {"dir": str(folder)}})  # what the run reads and does from now on
    planner, env = build_planner(cfg, manifest["stats"])
    if checkpoint is not None:  # another model's weights are refused before any file is touched
        run_folder.check_fits(planner, checkpoint, last)
    if cfg.trainer.compile:
        compile_for_training(getattr(planner.backbone, "inner", planner.backbone))  # model.knots: the wrapped one
    module = data_module(cfg, root, planner)
    processes = cpu_processes(cfg)
    threads_before = torch.get_num_threads()
    if processes > 1:  # every DDP process would otherwise take every core
        print(f"DDP on the CPU: {processes} processes, rank {run_folder.process_rank()} "
              f"trains with {threads.for_cpu_processes(processes)} torch thread(s)", flush=True)
    trainer = L.Trainer(
        max_epochs=cfg.trainer.max_epochs, max_time=cfg.trainer.max_time, accelerator=cfg.trainer.accelerator,
        check_val_every_n_epoch=cfg.trainer.val_every_n_epochs,
        devices=cfg.trainer.devices, precision=cfg.trainer.precision, logger=_loggers(cfg, folder),
        callbacks=checkpoint_callbacks(folder, cfg.trainer.snapshot_every_n_epochs) + ([] if on_terminal() else [epoch_lines()]),
        plugins=[AtomicCheckpointIO()],  # same-folder staging and rename, on any filesystem
        enable_progress_bar=on_terminal(),  # a log file gets one line per epoch instead
        default_root_dir=folder, log_every_n_steps=cfg.trainer.log_every_n_steps,
        deterministic=False, enable_model_summary=False)
    if not extra:  # everything is built: only now is anything deleted or written
        if claimed.clear:
            run_folder.clear_run(folder)
        folder.mkdir(parents=True, exist_ok=True)
        remove_partials(folder / "checkpoints")  # what a killed save left
        if checkpoint is not None:  # the rows of the epoch that was cut short are trained again
            run_folder.keep_metrics_until(folder / "logs" / "metrics.csv", int(checkpoint["epoch"]))
        run_folder.write_marker(folder, cfg)
        run_folder.save_config(folder, cfg)
        write_text(folder / "git.txt", _git_commit() + "\n")
        write_json(folder / "stats.json", manifest["stats"])
    try:  # weights_only whatever the environment says (the file was checked by load_checkpoint)
        trainer.fit(planner, module, ckpt_path=str(last) if checkpoint is not None else None, weights_only=True)
    finally:
        _finish_wandb(trainer)
    if not trainer.is_global_zero:  # a DDP worker: rank 0 evaluates and reports
        return None
    threads.apply(threads_before)  # the evaluation alone again
    evaluate_run(folder, planner=planner.to(eval_device(cfg)), env=env, cfg=cfg, epoch=trainer.current_epoch - 1)
    return folder


def cpu_processes(cfg: DictConfig) -> int:
    """How many training processes share this machine's CPU: ``trainer.devices`` when they
    train on the CPU (``trainer.accelerator`` cpu, or auto without CUDA), else 1."""
    on_cpu = cfg.trainer.accelerator == "cpu" or (cfg.trainer.accelerator == "auto" and not torch.cuda.is_available())
    return cfg.trainer.devices if on_cpu and cfg.trainer.devices > 1 else 1


def checkpoint_callbacks(folder: Path, snapshot_every: int = 0) -> list:
    """``checkpoints/best.ckpt`` (lowest val loss), ``checkpoints/last.ckpt`` (every epoch) and,
    with ``snapshot_every`` = N > 0, ``checkpoints/epoch-NNNN.ckpt`` after every N-th epoch
    (counted from 1; kept, for learning curves: ``ablate eval run=DIR checkpoint=epoch-0040``).

    Two callbacks: Lightning's ``save_last=True`` writes last.ckpt only when a best checkpoint
    is written, so once the val loss stopped improving, "last" (what ``resume`` and
    ``ablate eval`` read) would silently have been the best epoch's weights. "best" is
    considered after each validation only (``trainer.val_every_n_epochs``), "last" after
    every epoch."""
    from lightning.pytorch.callbacks import ModelCheckpoint

    where = Path(folder) / "checkpoints"
    kept = [ModelCheckpoint(dirpath=where, filename="best", monitor="val/loss", save_top_k=1,
                            save_on_train_epoch_end=False),
            ModelCheckpoint(dirpath=where, filename="last", monitor=None, save_top_k=1, every_n_epochs=1,
                            save_on_train_epoch_end=True)]
    return kept + ([snapshots(where, snapshot_every)] if snapshot_every else [])


def snapshots(where: Path, every: int):
    """A callback writing ``where/epoch-NNNN.ckpt`` after every ``every``-th epoch (from 1)."""
    from lightning.pytorch.callbacks import Callback

    class Snapshots(Callback):
        def on_train_epoch_end(self, trainer, pl_module) -> None:
            epoch = trainer.current_epoch + 1
            if epoch % every == 0:
                trainer.save_checkpoint(where / f"epoch-{epoch:04d}.ckpt", weights_only=False)  # as last.ckpt, said: no log line

    return Snapshots()


def _finish_wandb(trainer) -> None:
    """End this run's wandb run: otherwise the next fit in the same process (``ablate
    compare``, tests) would log into it."""
    from lightning.pytorch.loggers import WandbLogger

    for logger in trainer.loggers:
        if isinstance(logger, WandbLogger) and logger._experiment is not None:
            logger.experiment.finish()


def load_run(folder: Path, overrides: list[str] = ()) -> tuple[DictConfig, Planner, object]:
    """Config (with ``eval`` ``overrides``), planner and env of a run; the weights are
    ``checkpoints/<eval.checkpoint>.ckpt`` (last unless overridden), read ``weights_only``."""
    cfg, planner, env, _ = _load_run(folder, overrides)
    return cfg, planner, env


def _load_run(folder: Path, overrides: list[str] = ()) -> tuple[DictConfig, Planner, object, int | None]:
    """:func:`load_run`, and the epoch of the checkpoint loaded."""
    folder = Path(folder)
    for needed in ("config.yaml", "stats.json", "checkpoints/last.ckpt"):
        if not (folder / needed).exists():
            raise FileNotFoundError(f"{folder}: no {needed}; is this a finished `ablate fit` run?")
    cfg = OmegaConf.load(folder / "config.yaml")
    with open_dict(cfg):  # eval and model keys added since the run was made get their defaults
        defaults = compose([])
        cfg.eval = OmegaConf.merge(defaults.eval, cfg.eval)
        cfg.model = OmegaConf.merge(defaults.model, cfg.model)
    if overrides:
        cfg = compose_eval(cfg, overrides)
    weights = folder / "checkpoints" / f"{cfg.eval.checkpoint}.ckpt"
    if not weights.exists():
        kept = sorted(p.stem for p in weights.parent.glob("*.ckpt"))
        raise FileNotFoundError(f"{weights}: no such checkpoint (eval.checkpoint={cfg.eval.checkpoint}); "
                                f"this run has: {', '.join(kept)}")
    planner, env = build_planner(cfg, read_json(folder / "stats.json"))
    state = run_folder.load_checkpoint(weights)
    try:
        planner.load_state_dict(state["state_dict"])
    except RuntimeError as exc:  # e.g. a config.yaml that no longer describes these weights
        raise run_folder.CheckpointError(f"{weights}: does not fit the model that "
                                         f"{folder / 'config.yaml'} describes: {str(exc).splitlines()[0]}") from None
    return cfg, planner.to(eval_device(cfg)), env, state.get("epoch")


def evaluate_run(folder: Path, planner=None, env=None, cfg: DictConfig | None = None,
                 overrides: list[str] = (), tag: str = "", epoch: int | None = None) -> dict:
    """Evaluate a run (its config's ``eval`` section, overridable) and write its results, with
    the checkpoint scored (name, epoch, weights digest). A run loaded from its folder (``ablate
    eval``) is locked while it is scored, so never while its fit still trains it; ``planner``
    given (``ablate fit``'s closing evaluation, epoch ``epoch``): the caller holds the lock."""
    if planner is None:
        with run_folder.writing(folder):
            cfg, planner, env, epoch = _load_run(folder, overrides)
            return _evaluate(Path(folder), planner, env, cfg, tag, {"checkpoint": cfg.eval.checkpoint, "epoch": epoch})
    if overrides:
        cfg = compose_eval(cfg, overrides)
        planner = planner.to(eval_device(cfg))  # an eval.device override is where it runs
    return _evaluate(Path(folder), planner, env, cfg, tag, {"checkpoint": "last", "epoch": epoch})


def _evaluate(folder: Path, planner, env, cfg: DictConfig, tag: str, weights: dict) -> dict:
    """Score ``planner`` as ``cfg.eval`` says; ``weights`` names the checkpoint it holds."""
    bad = [name for name, p in planner.named_parameters() if not torch.isfinite(p).all()]
    if bad:
        raise ValueError(f"{folder}: the model's weights are not finite ({len(bad)} tensors, e.g. {bad[0]}): "
                         "nothing evaluated; retrain (e.g. with a lower optim.lr)")
    items = eval_items(cfg.eval, *load_dataset(dataset_root(cfg)))
    method = learned_method(cfg, planner, env)
    settings = recorded_settings(OmegaConf.to_container(cfg.eval))
    resume = progress_for(folder, tag, settings, method, items, planner)  # a killed evaluation goes on
    rows = evaluate(method, env, items, cfg.eval.ood, cfg.seed, resume=resume, **formula_settings(cfg.eval))
    refuse_nan_rows(rows, items, folder)
    summary = summarize(rows)
    weights = {**weights, "sha256": weights_digest(planner)}
    write_results(folder, rows, summary, settings, tag, weights=weights, model=parameter_counts(planner))
    resume.clear()
    return summary  # the commands print the rates (once)


_device = eval_device  # the old name, for callers outside the package
