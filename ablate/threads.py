"""How many torch threads a command uses: deliberate, not torch's guess.

torch starts one thread per core it sees, whatever share of the machine this process has. On
a shared or quota-limited CPU that oversubscribes it (on this project's 2-core machine two
processes of 2 threads each ran 2.5-5x slower than with 1 each; docs/benchmarks.md). The rule
here: a process uses the cores it may use (its CPU affinity, capped by a cgroup v2/v1 CPU quota),
or ``ABLATE_THREADS`` / ``ablate --threads N`` where given; ``ablate sweep --workers N`` splits
the cores between its workers by setting ``ABLATE_THREADS`` for each.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

ENV = "ABLATE_THREADS"
CGROUP_V2 = Path("/sys/fs/cgroup/cpu.max")
CGROUP_V1 = (Path("/sys/fs/cgroup/cpu/cpu.cfs_quota_us"), Path("/sys/fs/cgroup/cpu/cpu.cfs_period_us"))


def quota_cores(v2: Path = CGROUP_V2, v1: tuple[Path, Path] = CGROUP_V1) -> int | None:
    """Cores a cgroup CPU quota allows (rounded up), or None without a quota."""
    try:
        quota, period = v2.read_text().split()[:2]
        if quota != "max":
            return max(1, math.ceil(int(quota) / int(period)))
        return None
    except (OSError, ValueError):
        pass
    try:
        quota, period = (int(p.read_text()) for p in v1)
        return max(1, math.ceil(quota / period)) if quota > 0 and period > 0 else None
    except (OSError, ValueError):
        return None


def available_cores() -> int:
    """The cores this process may use: its CPU affinity, capped by a cgroup quota."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # no affinity on this platform
        cores = os.cpu_count() or 1
    quota = quota_cores()
    return max(1, min(cores, quota) if quota else cores)


def parse_threads(value: str | int, where: str) -> int:
    """A thread count from ``auto`` or a whole number >= 1; ValueError naming ``where``."""
    text = str(value).strip()
    if text == "auto":
        return available_cores()
    if text.isdigit() and int(text) >= 1:
        return int(text)
    raise ValueError(f"{where}={value!r}: must be auto or a whole number >= 1")


def configured() -> int:
    """``ABLATE_THREADS`` if set, else :func:`available_cores`."""
    value = os.environ.get(ENV)
    return available_cores() if value is None else parse_threads(value, ENV)


def apply(threads: int) -> int:
    """Make torch (and the OpenMP libraries started after this) use ``threads`` threads;
    child processes inherit it through ``ABLATE_THREADS``. Returns ``threads``."""
    import torch

    torch.set_num_threads(threads)
    os.environ[ENV] = str(threads)
    os.environ.setdefault("OMP_NUM_THREADS", str(threads))
    return threads


def share(workers: int, cores: int | None = None) -> int:
    """Threads for each of ``workers`` processes sharing ``cores`` (default: this process's)."""
    return max(1, (configured() if cores is None else cores) // max(1, workers))


def for_cpu_processes(processes: int) -> int:
    """Split this process's threads between ``processes`` CPU training processes (DDP with
    ``trainer.devices=N`` on the CPU: Lightning starts N-1 more, each inheriting the split
    through ``ABLATE_THREADS``/``OMP_NUM_THREADS``). Returns the threads each now uses."""
    threads = apply(share(processes))
    os.environ["OMP_NUM_THREADS"] = str(threads)
    return threads
