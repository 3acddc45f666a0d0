"""What a command prints by default: its own lines, not the libraries' banners, tips and
deprecation warnings (``ablate -v COMMAND`` keeps them all).

Quieted: wandb's terminal output (``WANDB_SILENT``: its "anonymous setting has no effect"
warning and the run summary block at the end; the files under ``<run>/wandb`` are written
as before), Lightning's "💡 Tip: ..." lines (litlogger, litmodels), and every
DeprecationWarning / FutureWarning that a library issues (e.g. Lightning's pytree
``isinstance(treespec, LeafSpec)``); those the project's own modules issue still show."""

from __future__ import annotations

import logging
import os
import warnings

OWN_MODULES = r"(ablate|encoders|backbones|envs|reports|sweeps)(\.|$)"
DEPRECATIONS = (DeprecationWarning, PendingDeprecationWarning, FutureWarning)
RANK_ZERO_LOGGERS = ("lightning.pytorch.utilities.rank_zero", "lightning.fabric.utilities.rank_zero",
                     "pytorch_lightning.utilities.rank_zero")


class DropTips(logging.Filter):
    """Lightning's advertising lines ("💡 Tip: For seamless cloud logging ...")."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith("💡 Tip")


VERBOSE_ENV = "ABLATE_VERBOSE"  # "1" in the children of an `ablate -v` command (a sweep's cells)


def inherited() -> bool:
    """Whether the command that started this process asked for ``-v``."""
    return os.environ.get(VERBOSE_ENV) == "1"


def apply(verbose: bool) -> None:
    """Quiet the libraries for this process and its children, unless ``verbose``."""
    os.environ[VERBOSE_ENV] = "1" if verbose else "0"
    for name in RANK_ZERO_LOGGERS:
        logger = logging.getLogger(name)
        for f in [f for f in logger.filters if isinstance(f, DropTips)]:  # an earlier call's, in this process
            logger.removeFilter(f)
        if not verbose:
            logger.addFilter(DropTips())
    if verbose:
        return
    os.environ.setdefault("WANDB_SILENT", "true")
    for category in DEPRECATIONS:
        warnings.filterwarnings("ignore", category=category)
        warnings.filterwarnings("default", category=category, module=OWN_MODULES)  # ours still show
