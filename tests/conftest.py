import os
import sys
from pathlib import Path

import pytest

# Lets test modules import the shared hypothesis strategies as ``strategies``.
sys.path.insert(0, str(Path(__file__).parent))


def pytest_configure(config) -> None:
    """Each pytest-xdist worker (``-n auto``, the default: one per core) takes its share of
    the cores as torch threads, as ``ablate sweep --workers`` does: N workers of N threads on
    N cores ran 2.3-4x slower (docs/benchmarks.md). Subprocesses inherit it (ABLATE_THREADS)."""
    workers = os.environ.get("PYTEST_XDIST_WORKER_COUNT")
    if workers and os.environ.get("PYTEST_XDIST_WORKER"):
        from ablate import threads

        threads.apply(threads.share(int(workers)))


def pytest_collection_modifyitems(config, items) -> None:
    """Tests marked ``heavy(seconds)`` run first, the longest first, so that pytest-xdist's
    workers end together instead of one running a minute-long test while the other idles.
    Tests marked ``gpu`` need CUDA: skipped where torch sees no CUDA device."""
    import torch

    def weight(item) -> float:
        mark = item.get_closest_marker("heavy")
        return 0 if mark is None else -(mark.args[0] if mark.args else 1)

    items.sort(key=weight)  # stable: the same order on every worker, as xdist requires
    if torch.cuda.is_available():
        return
    skip = pytest.mark.skip(reason="needs CUDA (torch.cuda.is_available() is False)")
    for item in items:
        if item.get_closest_marker("gpu") is not None:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory):
    """A 10-specification Linear dataset (read-only for the tests that share it)."""
    from ablate.data.generate import DataConfig, run
    from ablate.solver import SolverConfig

    out = tmp_path_factory.mktemp("data") / "linear"
    config = DataConfig(env="linear", n_specs=10, shard_size=5, workers=1, out=str(out),
                        solver=SolverConfig(starts=2, inits=2, iterations=40))
    return run(config, progress=False)


@pytest.fixture(scope="session")
def panda_data(tmp_path_factory):
    """An 8-specification Panda dataset, two of each template (read-only; needs the panda extra)."""
    from ablate.data.generate import DataConfig, run
    from ablate.solver import SolverConfig

    out = tmp_path_factory.mktemp("data") / "panda"
    config = DataConfig(env="panda", n_specs=8, shard_size=8, workers=1, out=str(out),
                        solver=SolverConfig(starts=2, inits=4, iterations=60))
    return run(config, progress=False)
