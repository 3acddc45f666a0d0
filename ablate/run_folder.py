"""A run folder belongs to one run: refused when used, resumed only by the same settings.

``ablate fit`` claims its folder before any work (:func:`claim`): an empty or new folder
starts a fresh run; a used one (``config.yaml``, checkpoints, results or logs in it) is
refused unless ``run.resume=true`` (the same model settings continue from
``checkpoints/last.ckpt``) or ``run.overwrite=true`` (the old run is deleted first).
Checkpoints are always read with ``torch.load(weights_only=True)`` (:func:`load_checkpoint`),
whatever ``TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD`` says. A resumed run keeps the rows of
``logs/metrics.csv`` up to its checkpoint's epoch (:class:`KeepingCSVLogger`).
"""

from __future__ import annotations

import csv
import io
import os
import pickle
import shutil
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from ablate import folder_lock
from ablate.config_rules import first_line
from ablate.data.shards import write_text

LOCK = ".ablate-run.lock"  # held (flock) by the one process writing the run: ablate fit, or an ablate eval of it
MARKER = "ablate-run.json"  # written by ablate fit alone: what makes a folder a run that overwrite may clear
USED = ("config.yaml", "checkpoints", "results.json", "logs", "eval.csv", "cell.json")  # cell.json: a sweep cell
SAME_MODEL = ("encoder", "backbone", "model", "env", "data.n_specs", "data.demos_per_spec", "data.seed")
RANK_VARIABLES = ("RANK", "LOCAL_RANK", "SLURM_PROCID", "NODE_RANK")


class RunFolderError(ValueError):
    """A run folder that this command may not use as asked."""


class CheckpointError(ValueError):
    """A checkpoint that cannot be read (truncated, corrupt, or refused by weights-only loading)."""


def is_extra_process() -> bool:
    """True in the processes Lightning's DDP (or SLURM) starts beside global rank 0: they
    run the same command, and rank 0 alone claims and writes the folder."""
    return any(os.environ.get(name, "0").strip() not in ("", "0") for name in RANK_VARIABLES)


def process_rank() -> int:
    """This process's local rank among Lightning's DDP processes (0 outside DDP)."""
    rank = os.environ.get("LOCAL_RANK", "0").strip()
    return int(rank) if rank.isdigit() else 0


def holder(folder: Path) -> dict | None:
    """The live process writing the run folder now (its pid, host, command, since), else None
    (:mod:`ablate.folder_lock`): a run with no results and no holder was interrupted."""
    return folder_lock.holder(Path(folder) / LOCK)


def is_used(folder: Path) -> bool:
    return any((Path(folder) / name).exists() for name in USED)


def claim(folder: Path, cfg: DictConfig) -> dict | None:
    """Check ``folder`` for this run before anything is written. Returns the checkpoint to
    resume from (``run.resume=true`` and a ``last.ckpt`` there), else None; raises
    :class:`RunFolderError` for a folder that would be mixed."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise RunFolderError(f"run.dir={folder}: exists and is not a folder")
    if not folder.exists() or not any(folder.iterdir()):
        return None
    if not is_used(folder):
        raise RunFolderError(f"run.dir={folder}: not empty and not a run folder; choose an empty or new run.dir")
    if cfg.run.overwrite:
        shutil.rmtree(folder)
        return None
    if not cfg.run.resume:
        raise RunFolderError(f"run.dir={folder} already holds a run: add run.resume=true to continue it, "
                             "run.overwrite=true to delete it first, or choose a new run.dir")
    if (folder / "config.yaml").exists():
        same_model(cfg, OmegaConf.load(folder / "config.yaml"), folder)
    last = folder / "checkpoints" / "last.ckpt"
    return load_checkpoint(last) if last.exists() else None


def same_model(cfg: DictConfig, saved: DictConfig, folder: Path) -> None:
    """Refuse to resume a run under other model or data settings than it was trained with."""
    for key in SAME_MODEL:
        new, old = OmegaConf.select(cfg, key), OmegaConf.select(saved, key)
        if old is not None and new != old:
            show = (lambda v: OmegaConf.to_container(v) if isinstance(v, DictConfig) else v)
            raise RunFolderError(f"run.dir={folder} was trained with {key}={show(old)}, this command has "
                                 f"{key}={show(new)}: resume with the run's own settings, or choose a new run.dir")


def load_checkpoint(path: Path) -> dict:
    """A checkpoint's dict, loaded weights-only (tensors and plain data, no code), on the CPU."""
    path = Path(path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        reason = first_line(exc)
        raise CheckpointError(f"{path}: refused by weights-only loading (it holds more than tensors and plain "
                              f"data; only checkpoints written by ablate fit load): {reason}") from None
    except (RuntimeError, EOFError, OSError, ValueError) as exc:
        reason = first_line(exc)
        raise CheckpointError(f"{path}: not a readable checkpoint (truncated or corrupt?): {reason}") from None
    if not isinstance(state, dict) or "state_dict" not in state:
        raise CheckpointError(f"{path}: not a Lightning checkpoint (no state_dict)")
    return state


def save_config(folder: Path, cfg: DictConfig) -> Path:
    """``config.yaml``, written atomically."""
    return write_text(Path(folder) / "config.yaml", OmegaConf.to_yaml(cfg))


def keep_metrics_until(path: Path, epoch: int) -> None:
    """Drop the rows of ``metrics.csv`` logged after ``epoch`` (a killed run's partial epoch,
    which the resumed run trains again); the rows up to it are kept, atomically."""
    if not Path(path).exists():
        return
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        fields, rows = reader.fieldnames or [], list(reader)
    kept = [r for r in rows if not r.get("epoch") or float(r["epoch"]) <= epoch]
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    writer.writerows(kept)
    write_text(path, out.getvalue())


def csv_logger(folder: Path):
    """Lightning's CSVLogger writing ``logs/metrics.csv``, appending to the rows already there
    (Lightning's own deletes them: a resumed run would lose its history)."""
    from lightning.pytorch.loggers import CSVLogger
    from lightning.pytorch.loggers.csv_logs import ExperimentWriter
    from lightning.pytorch.utilities import rank_zero_only

    class KeepingWriter(ExperimentWriter):
        def _check_log_dir_exists(self) -> None:  # Lightning's deletes metrics.csv here
            if os.path.isfile(self.metrics_file_path):
                with open(self.metrics_file_path, newline="") as f:
                    self.metrics_keys = sorted(next(csv.reader(f), []))

    class KeepingCSVLogger(CSVLogger):
        @property
        def experiment(self):
            if self._experiment is None and rank_zero_only.rank == 0:
                self._fs.makedirs(self.root_dir, exist_ok=True)
                self._experiment = KeepingWriter(log_dir=self.log_dir)
            return super().experiment

    return KeepingCSVLogger(folder, name="logs", version="")
