"""PointMaze: the simulator wrapper, the PD controller, demonstrations verified by exact
robustness, execution of plans, and a tiny ``ablate data`` + ``fit`` + ``eval`` run."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
import torch

import envs
from ablate.cli import main
from ablate.data.generate import DataConfig, run
from ablate.data.shards import load_dataset
from ablate.stl import Eventually, Until, parse, robustness
from envs.maze import MazeGrid, corner_waypoints
from envs.maze_specs import goal_atom
from envs.pointmaze import _SIM, point_sim

GRID = MazeGrid()
SMALL = ["encoder.hidden=16", "encoder.out_dim=16", "model.dim=8", "model.x0_dim=8"]


@pytest.fixture(scope="module")
def maze_data(tmp_path_factory):
    """An 8-specification PointMaze dataset (2 of each template), 2 demos each."""
    out = tmp_path_factory.mktemp("data") / "pointmaze"
    return run(DataConfig(env="pointmaze", n_specs=8, shard_size=4, workers=1, out=str(out)), progress=False)


def test_simulator_leaves_no_temp_file_and_integrate_refuses() -> None:
    point_sim()
    assert not os.path.exists(_SIM["env"].unwrapped.tmp_xml_file_path)
    env = envs.make("pointmaze")
    assert env.simulated and env.horizon == 512 and env.horizon % 8 == 0
    with pytest.raises(NotImplementedError, match="simulated in MuJoCo.*env.execute"):
        env.rollout(torch.zeros(1, 4), torch.zeros(1, 512, 2))


def test_pd_controller_reaches_a_far_goal_cell() -> None:
    env = envs.make("pointmaze")
    start, goal = (1, 1), (7, 10)  # opposite corners, 19 cells apart
    path = GRID.astar(start, goal)
    cells = corner_waypoints(path, keep=[goal])
    waypoints = np.array([GRID.cell_to_xy(c) for c in cells])
    x0 = np.array([*GRID.cell_to_xy(start), 0.0, 0.0])
    states, controls, ok = env.track_tour(x0, waypoints, np.array([c == goal for c in cells]))
    assert ok and states.shape == (513, 4) and controls.shape == (512, 2)
    assert np.abs(controls).max() <= 1.0 and np.array_equal(states[0], x0)
    depth = goal_atom(GRID, goal).side / 2 - np.abs(states[:, :2] - GRID.cell_to_xy(goal)).max(-1)
    arrived = int(np.argmax(depth > 0.3))
    assert 0 < arrived < 450 and depth[arrived:].min() > 0.25  # reached in time and stays
    assert all(GRID.is_free(GRID.xy_to_cell(p)) for p in states[:, :2])  # never inside a wall


def test_a_run_does_not_depend_on_the_runs_before_it() -> None:
    env = envs.make("pointmaze")
    waypoints, goal = np.array([GRID.cell_to_xy((1, 4))]), np.array([True])
    x0 = np.array([*GRID.cell_to_xy((1, 1)), 0.0, 0.0])
    first = env.track_tour(x0, waypoints, goal)[0]
    other = np.array([*GRID.cell_to_xy((7, 10)), 1.0, -1.0])
    env.track_tour(other, np.array([GRID.cell_to_xy((5, 8))]), goal)
    assert np.array_equal(env.track_tour(x0, waypoints, goal)[0], first)


def test_every_stored_demonstration_verifies(maze_data) -> None:
    manifest, specs, demos = load_dataset(maze_data)
    assert manifest["templates"]["partial"]["specs"] == 2
    assert all(row["solved"] == row["specs"] for row in manifest["templates"].values())
    assert len(manifest["stats"]["states"]["mean"]) == 4 and len(manifest["stats"]["controls"]["std"]) == 2
    sim = point_sim()
    for j, index in enumerate(specs["spec_index"]):
        formula = parse(str(specs["formula"][j]))
        for node in formula.walk():  # calibrated, within the horizon
            if isinstance(node, (Eventually, Until)):
                assert 0 <= node.a <= node.b <= 511
        rows = np.nonzero(demos["spec_index"] == index)[0]
        assert len(rows) == specs["n_demos"][j] == 2
        states = torch.as_tensor(demos["states"][rows], dtype=torch.float64)
        rho = robustness(formula, states[..., :2])
        assert (rho > 0).all()
        np.testing.assert_allclose(rho.numpy(), demos["robustness"][rows], atol=1e-5)
        for r in rows:  # the stored controls replayed in the simulator give the stored states
            assert np.array_equal(demos["states"][r][0], demos["x0"][r])
            sim.set_state(demos["x0"][r][:2].astype(np.float64), demos["x0"][r][2:].astype(np.float64))
            replay = [sim.step(u.astype(np.float64))[0] for u in demos["controls"][r]]
            np.testing.assert_allclose(np.array(replay), demos["states"][r][1:], atol=1e-3)


def test_execute_tracks_a_plan(maze_data) -> None:
    _, specs, demos = load_dataset(maze_data)
    env = envs.make("pointmaze")
    for r in (0, 5, 11):
        x0, plan, controls = (torch.as_tensor(demos[k][r]) for k in ("x0", "states", "controls"))
        executed = env.execute(x0, plan, controls)
        assert executed.shape == plan.shape and executed.dtype == plan.dtype
        assert (executed[:, :2] - plan[:, :2]).abs().max() < 0.05
        # a plan with the controls zeroed is still tracked (feedback), less tightly
        loose = env.execute(x0, plan, torch.zeros_like(controls))
        assert (loose[:, :2] - plan[:, :2]).abs().max() < 0.2
        formula = parse(str(specs["formula"][specs["spec_index"] == demos["spec_index"][r]][0]))
        assert robustness(formula, executed[None, :, :2].double()).item() > 0


def test_fit_and_eval_end_to_end(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("ABLATE_HOME", str(tmp_path / "home"))
    run_dir = tmp_path / "run"
    args = ["fit", "env=pointmaze", "data.n_specs=8", "data.workers=1", f"run.dir={run_dir}",
            "trainer.max_epochs=1", "logger.wandb=disabled", "eval.n_specs=2", "eval.samples=4",
            "eval.ode_steps=2", "trainer.batch_size=8", *SMALL]
    assert main(args) == 0
    assert "train: satisfaction" in capsys.readouterr().out
    results = json.loads((run_dir / "results.json").read_text())
    for split, n in (("train", 2), ("val", 1)):  # 8 specs: 6 train, 2 val (spec 4 has a demo)
        m = results["metrics"][split]
        assert m["n_specs"] >= n and 0 <= m["satisfaction"] <= 1 and m["seconds_median"] > 0
    data = tmp_path / "home" / "data" / "pointmaze-n8-d2-s0"
    assert main(["data", "show", f"path={data}", "n=4"]) == 0
    assert (data / "show.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a typed specification: the best plan is executed in the simulator and drawn
    x0 = [str(v) for v in results_x0(data)]
    out = tmp_path / "plan.png"
    assert main(["plan", "F[0,511] box(-4.5, 3, 1)", f"run={run_dir}", f"x0=[{','.join(x0)}]",
                 "samples=4", "ode_steps=2", f"out={out}"]) == 0
    assert "executed robustness" in capsys.readouterr().out
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # three numbers are neither (x, y) nor the full state
    assert main(["plan", "F[0,511] box(-4.5, 3, 1)", f"run={run_dir}", "x0=[1,2,3]"]) == 2
    assert "x0 needs 2 numbers (x, y) or 4 numbers" in capsys.readouterr().err


def results_x0(data) -> list[float]:
    """The first stored demonstration's initial state (x, y, vx, vy)."""
    from ablate.data.shards import load_dataset

    _, _, demos = load_dataset(data)
    return demos["x0"][0].tolist()
