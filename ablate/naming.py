"""Names and places that run folders and reports share. Imports nothing of the project, so
``reports`` (which reads result files only) can use it without loading model code."""

from __future__ import annotations

import os
from pathlib import Path


def model_name(backbone: str, net: str = "unet") -> str:
    """A trained model's name in run folders and reports: the backbone, with ``-<net>`` where
    its network is not the paper's U-Net (``flow``, ``flow-mlp``)."""
    return backbone if net == "unet" else f"{backbone}-{net}"


def ablate_home() -> Path:
    """Root for data and runs: ``$ABLATE_HOME``, default ``~/.cache/ablate``."""
    return Path(os.environ.get("ABLATE_HOME", Path.home() / ".cache" / "ablate"))
