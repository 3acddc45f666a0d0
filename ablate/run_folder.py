"""A run folder belongs to one run: refused when used, resumed only by the same settings.

``ablate fit`` takes the folder's lock first (:func:`writing`: one writer; ``ablate eval`` of
the run takes it too), then claims it (:func:`claim`) before any work: an empty or new folder
starts a fresh run; a used one is refused unless ``run.resume=true`` (the same model settings
continue from ``checkpoints/last.ckpt``, checked against the model before any file is touched:
:func:`check_fits`) or ``run.overwrite=true`` on a folder holding ``ablate-run.json`` (the
marker only ``ablate fit`` writes): once everything is built, the files the old run wrote
(:data:`RUN_FILES`) are deleted and a user's other files kept (:func:`clear_run`).
Checkpoints are always read with ``torch.load(weights_only=True)`` (:func:`load_checkpoint`),
whatever ``TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD`` says. A resumed run keeps the rows of
``logs/metrics.csv`` up to its checkpoint's epoch (:class:`KeepingCSVLogger`).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import fnmatch
import hashlib
import io
import json
import os
import pickle
import shutil
from pathlib import Path
from typing import Iterator

import torch
from omegaconf import DictConfig, OmegaConf

from ablate import folder_lock
from ablate.config_rules import first_line
from ablate.data.shards import read_json, write_json, write_text

LOCK = ".ablate-run.lock"  # held (flock) by the one process writing the run: ablate fit, or an ablate eval of it
MARKER = "ablate-run.json"  # written by ablate fit alone: what makes a folder a run that overwrite may clear
# What a run writes: overwrite deletes these names, nothing else (a user's files stay)
RUN_FILES = (MARKER, "config.yaml", "git.txt", "stats.json", "logs", "checkpoints", "wandb", "results*.json",
             "eval*.csv", "eval*.partial.json", "scenes.json", "plan.png")
SWEEP_FILES = ("cell.json", "log.txt")  # what ablate sweep writes in a cell's folder (kept by overwrite)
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


def _entries(folder: Path) -> list[Path]:
    """What ``folder`` holds, its lock file aside."""
    return [p for p in Path(folder).iterdir() if p.name != LOCK] if Path(folder).is_dir() else []


def run_files(folder: Path) -> list[Path]:
    """The entries of ``folder`` that a run writes (:data:`RUN_FILES`): what overwrite deletes."""
    return [p for p in _entries(folder) if any(fnmatch.fnmatchcase(p.name, pattern) for pattern in RUN_FILES)]


def foreign(folder: Path) -> list[Path]:
    """Entries of ``folder`` that no ``ablate`` command writes (a user's files)."""
    ours = set(run_files(folder))
    return [p for p in _entries(folder) if p not in ours and p.name not in SWEEP_FILES]


def settings_digest(cfg: DictConfig) -> str:
    """A digest of the settings that make a run this run (:data:`SAME_MODEL`)."""
    chosen = {key: OmegaConf.select(cfg, key) for key in SAME_MODEL}
    chosen = {k: OmegaConf.to_container(v) if isinstance(v, DictConfig) else v for k, v in chosen.items()}
    return hashlib.sha256(json.dumps(chosen, sort_keys=True, default=str).encode()).hexdigest()[:16]


def write_marker(folder: Path, cfg: DictConfig) -> Path:
    """``ablate-run.json``: the folder is a run of ``ablate fit`` with these settings."""
    return write_json(Path(folder) / MARKER, {"written_by": "ablate fit", "settings_digest": settings_digest(cfg)})


def marked(folder: Path) -> bool:
    """True where ``ablate fit`` wrote its marker (a readable one) into ``folder``."""
    try:
        return read_json(Path(folder) / MARKER).get("written_by") == "ablate fit"
    except (OSError, ValueError, AttributeError):
        return False


@dataclasses.dataclass
class Claim:
    """What :func:`claim` found: a checkpoint to resume from, and whether the old run's files
    are to be deleted (``run.overwrite=true``) once everything is built (:func:`clear_run`)."""

    checkpoint: dict | None = None
    clear: bool = False


def claim(folder: Path, cfg: DictConfig) -> Claim:
    """Check ``folder`` for this run before anything is written or deleted; raises
    :class:`RunFolderError` for a folder that would be mixed or a deletion not of a run."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise RunFolderError(f"run.dir={folder}: exists and is not a folder")
    if not _entries(folder):
        return Claim()
    others = foreign(folder)
    if not is_used(folder) or (others and not marked(folder)):
        shown = ", ".join(p.name for p in others[:3]) + (" ..." if len(others) > 3 else "")
        raise RunFolderError(f"run.dir={folder}: not empty and not a run folder (it holds {shown}); "
                             "choose an empty or new run.dir")
    if cfg.run.overwrite:
        if not marked(folder):
            raise RunFolderError(f"run.dir={folder}: no {MARKER} (written by ablate fit), so nothing here is known "
                                 "to be a run; run.overwrite deletes only marked runs: delete it yourself, or "
                                 "choose a new run.dir")
        return Claim(clear=True)
    if not cfg.run.resume:
        raise RunFolderError(f"run.dir={folder} already holds a run: add run.resume=true to continue it, "
                             "run.overwrite=true to delete it first, or choose a new run.dir")
    if (folder / "config.yaml").exists():
        same_model(cfg, OmegaConf.load(folder / "config.yaml"), folder)
    last = folder / "checkpoints" / "last.ckpt"
    return Claim(checkpoint=load_checkpoint(last) if last.exists() else None)


def clear_run(folder: Path) -> list[Path]:
    """Delete the files a run wrote in ``folder`` (:func:`run_files`), nothing else; a
    symbolic link is removed, never followed."""
    gone = run_files(folder)
    for path in gone:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
    return gone


@contextlib.contextmanager
def writing(folder: Path) -> Iterator[Path]:
    """Be the one process writing ``folder`` (its lock, :mod:`ablate.folder_lock`) while the
    block runs: a second ``ablate fit`` into it, or an ``ablate eval`` of it, is refused. A
    folder this call made is removed again if it is left empty. Re-entrant in one process."""
    folder = Path(folder)
    key = os.path.realpath(folder)
    if key in _HELD:  # this process holds it already (a sweep cell around its fit and evaluations)
        yield folder
        return
    made = not folder.exists()
    if folder.exists() and not folder.is_dir():
        raise RunFolderError(f"run.dir={folder}: exists and is not a folder")
    folder.mkdir(parents=True, exist_ok=True)
    try:
        with contextlib.ExitStack() as stack:
            try:
                stack.enter_context(folder_lock.hold(folder / LOCK, f"run.dir={folder} is in use by another process"))
            except folder_lock.FolderBusy as exc:
                raise RunFolderError(f"{exc}; wait for it to end or choose another run.dir") from None
            _HELD.add(key)
            try:
                yield folder
            finally:
                _HELD.discard(key)
    finally:
        if made and folder.is_dir() and not any(folder.iterdir()):
            folder.rmdir()


_HELD: set[str] = set()  # the run folders this process holds (writing() is re-entrant)


def check_fits(model: torch.nn.Module, checkpoint: dict, path: Path) -> None:
    """Refuse, in one line naming the first mismatch, a checkpoint whose weights do not fit
    ``model``; touches neither the model nor any file."""
    mine = model.state_dict()
    theirs = checkpoint.get("state_dict", {})
    missing = [k for k in mine if k not in theirs]
    extra = [k for k in theirs if k not in mine]
    shapes = [k for k in mine if k in theirs and hasattr(theirs[k], "shape") and tuple(theirs[k].shape) != tuple(mine[k].shape)]
    if missing or extra or shapes:
        if shapes:
            k = shapes[0]
            what = f"size mismatch for {k}: the checkpoint has {tuple(theirs[k].shape)}, the model {tuple(mine[k].shape)}"
        elif missing:
            what = f"{len(missing)} weights missing, e.g. {missing[0]}"
        else:
            what = f"{len(extra)} unexpected weights, e.g. {extra[0]}"
        raise CheckpointError(f"{path}: does not fit the model these settings build ({what}); "
                              "nothing was changed in the run folder")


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
