"""Where cells run: ``local`` (N worker processes on this machine, one GPU each when there
are GPUs) or ``submitit`` (a SLURM array job through the submitit package; ``cluster=local``
runs the same path on this machine, which is how it is tested). Each cell runs in a process
of its own (``python -m ablate.sweep.cell``), so one failure never stops the others."""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from ablate.sweep.cell import CELL_FILE
from ablate.threads import ENV as THREADS_ENV
from ablate.threads import share

LOG_FILE = "log.txt"
DONE_LINE = "=== cell process ended after"
_live: set[subprocess.Popen] = set()  # the cell processes running now (run_local stops them when interrupted)
_stopping = threading.Event()
_lock = threading.Lock()


@dataclass
class Outcome:
    folder: Path
    ok: bool
    log: Path
    seconds: float


def _gpu_count() -> int:
    try:
        import torch

        return torch.cuda.device_count()
    except Exception:  # noqa: BLE001  (no usable torch/CUDA: CPU only)
        return 0


def _run_one(folder: Path, gpus: queue.Queue | None, threads: int | None = None) -> Outcome:
    env = dict(os.environ)
    if threads is not None:  # this worker's share of the cores (ablate.threads)
        env[THREADS_ENV] = env["OMP_NUM_THREADS"] = str(threads)
    gpu = gpus.get() if gpus is not None else None
    if gpu is not None:
        env["CUDA_VISIBLE_DEVICES"] = str(gpu)
    log = folder / LOG_FILE
    start = time.perf_counter()
    try:
        with open(log, "a") as f:
            f.write(f"\n=== {time.strftime('%Y-%m-%d %H:%M:%S')} ablate.sweep.cell {folder.name}\n")
            f.flush()
            with _lock:
                if _stopping.is_set():  # interrupted before this cell started
                    return Outcome(folder, False, log, 0.0)
                process = subprocess.Popen([sys.executable, "-m", "ablate.sweep.cell", str(folder / CELL_FILE)],
                                           stdout=f, stderr=subprocess.STDOUT, env=env)
                _live.add(process)
            try:
                code = process.wait()
            finally:
                _live.discard(process)
            f.write(f"{DONE_LINE} {time.perf_counter() - start:.1f} s, exit {code}\n")  # what dry-run costs read
    finally:
        if gpu is not None:
            gpus.put(gpu)
    return Outcome(folder, code == 0, log, time.perf_counter() - start)


def run_local(folders: list[Path], workers: int = 1, progress: bool = True) -> list[Outcome]:
    """Run each cell folder's ``cell.json`` with ``workers`` processes at a time, each with its
    share of this process's cores as torch threads (:func:`ablate.threads.share`)."""
    gpus = None
    if (count := _gpu_count()) > 0:
        gpus = queue.Queue()
        for i in range(count):
            gpus.put(i)
        workers = min(workers, count)
    workers = max(1, min(workers, len(folders)))
    each = share(workers)
    out = []
    _stopping.clear()
    pool = ThreadPoolExecutor(max_workers=workers)
    try:
        futures = [pool.submit(_run_one, folder, gpus, each) for folder in folders]
        for future in tqdm(as_completed(futures), total=len(futures), desc="cells", unit="cell", disable=not progress):
            out.append(future.result())
    except BaseException:  # Ctrl-C or SIGTERM: stop the running cells (they resume when the sweep reruns)
        stop_cells()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return out


def stop_cells(grace: float = 20.0) -> None:
    """Interrupt every running cell process (SIGINT, as Ctrl-C in a terminal would), start no
    new one, and kill those still running after ``grace`` seconds."""
    with _lock:
        _stopping.set()
        running = list(_live)
    for process in running:
        process.send_signal(signal.SIGINT)
    deadline = time.monotonic() + grace
    for process in running:
        try:
            process.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def _submitit_cell(cell_json: str) -> str:
    """The function each array task runs (in its own process on the cluster node)."""
    from ablate.sweep.cell import main

    main([cell_json])
    return cell_json


def check_submitit(options: dict, where: str) -> None:
    """Refuse, before anything is made, submitit settings that ``run_submitit`` would fail on:
    the package missing, an unknown ``parameters`` key (submitit's own check, on an executor
    in a temporary folder that submits nothing)."""
    import tempfile

    try:
        import submitit
    except ImportError:
        raise ValueError("the submitit executor needs the submitit package: pip install -e '.[slurm]'") from None
    parameters = options.get("parameters") or {}
    if not isinstance(parameters, dict):
        raise ValueError(f"{where}: executor.parameters: expected a mapping, got {parameters!r}")
    with tempfile.TemporaryDirectory() as folder:
        try:
            executor = submitit.AutoExecutor(folder=folder, cluster=options.get("cluster"))
            executor.update_parameters(**parameters)
        except (NameError, TypeError, ValueError, RuntimeError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"{where}: executor: submitit refuses these settings: {reason}") from None


def run_submitit(folders: list[Path], root: Path, options: dict, progress: bool = True) -> list[Outcome]:
    """Submit every cell as one task of a submitit array job and wait for them.

    ``options``: ``cluster`` (None: SLURM if available, else local; "local"; "debug") and
    ``parameters`` (passed to ``update_parameters``, e.g. ``slurm_partition``,
    ``gpus_per_node``, ``timeout_min``)."""
    try:
        import submitit
    except ImportError:
        raise ValueError("the submitit executor needs the submitit package: pip install -e '.[slurm]'") from None
    executor = submitit.AutoExecutor(folder=root / ".submitit" / "%j", cluster=options.get("cluster"))
    executor.update_parameters(**(options.get("parameters") or {"timeout_min": 24 * 60}))
    start = time.perf_counter()
    jobs = executor.map_array(_submitit_cell, [str(f / CELL_FILE) for f in folders])
    out = []
    for folder, job in tqdm(list(zip(folders, jobs)), desc="cells", unit="cell", disable=not progress):
        try:
            job.result()
            ok = True
        except Exception:  # noqa: BLE001  (the job's own log says what failed)
            ok = False
        out.append(Outcome(folder, ok, Path(job.paths.stderr), time.perf_counter() - start))
    return out
