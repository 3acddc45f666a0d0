"""Worker processes that end with the process that started them: ``ablate data``'s pool
workers, killed with their parent (``kill -9``, a cluster's time limit), would otherwise go
on generating shards that nobody collects, holding CPU and memory. Linux's
``PR_SET_PDEATHSIG`` sends them SIGTERM when the parent dies; elsewhere this does nothing
(the workers then end at their next task, when the pool's pipe is gone)."""

from __future__ import annotations

import ctypes
import os
import signal
import sys

PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent() -> None:
    """A pool initializer: SIGTERM this process when its parent dies (Linux)."""
    if not sys.platform.startswith("linux"):
        return
    parent = os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):  # no prctl (a musl without it): nothing to do
        return
    if os.getppid() != parent:  # the parent died before prctl took effect
        os.kill(os.getpid(), signal.SIGTERM)
