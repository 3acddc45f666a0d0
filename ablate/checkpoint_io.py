"""Checkpoints written atomically on any filesystem.

Lightning's own writer stages the file in the temporary directory and ``shutil.move``s it,
which across filesystems (a tmpfs ``/tmp``, runs on disk or NFS) is a copy *into* the
existing ``last.ckpt``: a kill during it leaves a truncated checkpoint where a good one was.
Here the bytes go to ``.<name>.partial`` beside the target, are flushed to disk, and
``os.replace`` swaps them in: a reader sees the old checkpoint or the new one, never half.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch
from lightning.fabric.plugins.io.torch_io import TorchCheckpointIO


def partial_path(path: Path) -> Path:
    """Where the checkpoint ``path`` is staged while it is written."""
    path = Path(path)
    return path.with_name(f".{path.name}.partial")


def save_atomic(checkpoint: dict, path: Path) -> None:
    """``torch.save`` ``checkpoint`` to ``path`` atomically (a same-folder staging file, fsync,
    rename); the staging file is removed if the write fails."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    staged = partial_path(path)
    try:
        with open(staged, "wb") as f:
            torch.save(checkpoint, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(staged, path)
    except BaseException:
        staged.unlink(missing_ok=True)
        raise
    try:  # the rename itself reaches the disk with its folder
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass


def remove_partials(folder: Path) -> list[Path]:
    """Delete staging files a killed save left in ``folder`` (never a finished checkpoint)."""
    left = sorted(Path(folder).glob(".*.ckpt.partial")) if Path(folder).is_dir() else []
    for path in left:
        path.unlink(missing_ok=True)
    return left


class AtomicCheckpointIO(TorchCheckpointIO):
    """Lightning's checkpoint plugin with :func:`save_atomic` as its writer (local paths)."""

    def save_checkpoint(self, checkpoint: dict, path, storage_options=None) -> None:
        if storage_options is not None:
            raise TypeError(f"{type(self).__name__}.save_checkpoint takes no storage_options")
        save_atomic(checkpoint, Path(path))
