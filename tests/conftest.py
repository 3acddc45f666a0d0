import sys
from pathlib import Path

import pytest

# Lets test modules import the shared hypothesis strategies as ``strategies``.
sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory):
    """A 10-specification Linear dataset (read-only for the tests that share it)."""
    from ablate.data.generate import DataConfig, run
    from ablate.solver import SolverConfig

    out = tmp_path_factory.mktemp("data") / "linear"
    config = DataConfig(env="linear", n_specs=10, shard_size=5, workers=1, out=str(out),
                        solver=SolverConfig(starts=2, inits=2, iterations=40))
    return run(config, progress=False)
