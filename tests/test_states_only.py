"""Planning positions only (``model.states_only``, the reference's ``--partial_xy``): the
mazes' states completed from planned positions, the planner's rows and decoding, a fit and
evaluation end to end, and the settings it refuses."""

from __future__ import annotations

import json

import pytest
import torch

import envs
from ablate.cli import main
from ablate.data.generate import DataConfig, run
from ablate.data.shards import load_dataset

SMALL = ["encoder.hidden=16", "encoder.out_dim=16", "model.dim=8", "model.x0_dim=8"]


@pytest.fixture(scope="module")
def maze_data(tmp_path_factory):
    out = tmp_path_factory.mktemp("data") / "pointmaze"
    return run(DataConfig(env="pointmaze", n_specs=8, shard_size=4, workers=1, out=str(out)), progress=False)


def test_pointmaze_states_follow_from_their_positions_as_in_the_simulator(maze_data) -> None:
    """The demonstrations' velocities are the simulator's p_{t+1} = p_t + dt v_{t+1}: completing
    their positions gives them back (all but the first, which the planner takes from x0)."""
    demos = load_dataset(maze_data)[2]
    states = torch.as_tensor(demos["states"][:6])  # (6, T + 1, 4)
    done = envs.make("pointmaze").states_from_positions(states[..., :2])
    assert done.shape == states.shape and torch.equal(done[..., :2], states[..., :2])
    assert torch.allclose(done[:, 1:, 2:], states[:, 1:, 2:], atol=1e-3) and not done[:, 0, 2:].any()


def test_antmaze_positions_are_its_states_and_a_flat_env_cannot_complete_them() -> None:
    xy = torch.randn(3, 5, 2)
    assert envs.make("antmaze").states_from_positions(xy) is xy
    with pytest.raises(ValueError, match="'dubins' cannot complete its 4-number states"):
        envs.make("dubins").states_from_positions(xy)


def test_a_positions_only_planner_has_two_channels_and_decodes_to_tracked_states(maze_data) -> None:
    from omegaconf import OmegaConf

    from ablate.config import compose
    from ablate.factory import build_planner

    cfg = compose(["env=pointmaze", "model.states_only=true", *SMALL])
    planner, env = build_planner(OmegaConf.create(OmegaConf.to_container(cfg)), load_dataset(maze_data)[0]["stats"])
    assert planner.channels == 2
    batch = {"states": torch.randn(3, env.horizon + 1, 4), "controls": torch.randn(3, env.horizon, 2)}
    assert torch.equal(planner.rows(batch), batch["states"][:, 1:, :2])
    x0 = torch.tensor([1.0, 2.0, 0.5, -0.5])
    controls, states = planner.decode(planner.normalizer.encode("states", batch["states"])[:, 1:, :2], x0)
    assert controls.shape == (3, env.horizon, 2) and not controls.any()  # the tracker finds the controls
    assert torch.equal(states[:, 0], x0.expand(3, -1))
    assert torch.allclose(states[:, 1:, :2], batch["states"][:, 1:, :2], atol=1e-5)
    assert torch.allclose(states[:, 2:, 2:], torch.diff(states[:, 1:, :2], dim=1) / env.dt, atol=1e-3)


def test_fit_and_eval_positions_only_end_to_end(maze_data, tmp_path, capsys) -> None:
    run_dir = tmp_path / "run"
    assert main(["fit", "env=pointmaze", f"data.path={maze_data}", f"run.dir={run_dir}", "model.states_only=true",
                 "trainer.max_epochs=1", "logger.wandb=disabled", "eval.n_specs=2", "eval.samples=4",
                 "eval.ode_steps=2", "trainer.batch_size=8", *SMALL]) == 0
    assert "val: satisfaction" in capsys.readouterr().out
    m = json.loads((run_dir / "results.json").read_text())["metrics"]["val"]
    assert 0 <= m["satisfaction"] <= 1 and m["plan_gap_mean"] >= 0  # executed by the tracker


@pytest.mark.parametrize("overrides, message", [
    (["env=linear"], "env linear scores the rollout of the planned controls"),
    (["env=pointmaze", "backbone=ctg"], "backbone ctg guides through the planned controls"),
    (["env=pointmaze", "model.states_only=maybe"], "model.states_only=maybe: expected bool"),
])
def test_positions_only_is_refused_where_controls_are_scored_or_guided(overrides, message, capsys) -> None:
    setting = [] if overrides[-1].startswith("model.states_only") else ["model.states_only=true"]
    assert main(["fit", *overrides, *setting, "data.path=/nonexistent"]) == 2  # the settings are checked first
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
