import os
import sys
from pathlib import Path

import pytest

# Lets test modules import the shared hypothesis strategies as ``strategies``.
sys.path.insert(0, str(Path(__file__).parent))


HOME_KEY = "ablate_home"  # the suite's own ABLATE_HOME, handed from the controller to each xdist worker
_HOME = pytest.StashKey[tuple]()  # (that folder, the ABLATE_HOME before it)


def pytest_configure(config) -> None:
    """The suite runs under an ABLATE_HOME of its own (:func:`_own_home`), never the user's.
    Each pytest-xdist worker (``-n auto``, the default: one per core) takes its share of
    the cores as torch threads, as ``ablate sweep --workers`` does: N workers of N threads on
    N cores ran 2.3-4x slower (docs/benchmarks.md). Subprocesses inherit both (ABLATE_THREADS)."""
    _own_home(config)
    workers = os.environ.get("PYTEST_XDIST_WORKER_COUNT")
    if workers and os.environ.get("PYTEST_XDIST_WORKER"):
        from ablate import threads

        threads.apply(threads.share(int(workers)))


def _own_home(config) -> None:
    """Point ABLATE_HOME at a temporary folder for the whole run: made once by the controlling
    process (or the only one, without xdist), handed to every xdist worker (one folder for
    all, so a dataset a test builds under it is built once: ``ablate data`` locks it), and
    removed when the run ends. Tests that need another home still set it themselves."""
    import tempfile

    workerinput = getattr(config, "workerinput", None)
    if workerinput is not None and HOME_KEY in workerinput:
        os.environ["ABLATE_HOME"] = workerinput[HOME_KEY]
        return
    home = tempfile.mkdtemp(prefix="ablate-tests-")
    config.stash[_HOME] = (home, os.environ.get("ABLATE_HOME"))
    os.environ["ABLATE_HOME"] = home


@pytest.hookimpl(optionalhook=True)  # a pytest-xdist hook: a worker starts
def pytest_configure_node(node) -> None:
    node.workerinput[HOME_KEY] = os.environ["ABLATE_HOME"]


def pytest_unconfigure(config) -> None:
    import shutil

    if _HOME in config.stash:
        home, before = config.stash[_HOME]
        shutil.rmtree(home, ignore_errors=True)
        if before is None:
            os.environ.pop("ABLATE_HOME", None)
        else:
            os.environ["ABLATE_HOME"] = before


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
