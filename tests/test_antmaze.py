"""AntMaze through ``envs.ant_control``: the simulator's frame against the grid's cell units,
the controller reaching a nearby goal cell, verified demonstrations, and plan execution."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import envs
from ablate.data.generate import DataConfig, run
from ablate.data.shards import load_dataset
from ablate.stl import parse, robustness
from ablate.stl.templates import TEMPLATES
from envs.antmaze import AntMazeEnv, ant_sim, spaced_waypoints
from envs.maze import LARGE_MAZE, MazeGrid
from envs.maze_specs import plan_tour

GRID = MazeGrid()


@pytest.fixture(scope="module")
def ant_data(tmp_path_factory):
    """Four AntMaze specifications (one per template), up to two demonstrations each (the
    controller's runs cost about 2.5 s a specification here)."""
    out = tmp_path_factory.mktemp("data") / "antmaze"
    return run(DataConfig(env="antmaze", n_specs=4, shard_size=2, workers=1, out=str(out)),
               progress=False)


def test_states_are_simulator_metres_over_the_maze_scaling() -> None:
    env = envs.make("antmaze")
    sim, _ = ant_sim(env.controller)
    assert sim.maze.maze_size_scaling == env.sim_scaling == 4
    assert sim.maze.maze_map == [list(r) for r in LARGE_MAZE]
    world = MazeGrid(scaling=4)
    for cell in GRID.free_cells:
        np.testing.assert_allclose(world.cell_to_xy(cell), sim.maze.cell_rowcol_to_xy(np.array(cell)))
        sim.reset_to(world.cell_to_xy(cell))
        np.testing.assert_allclose(sim.xy() / env.sim_scaling, GRID.cell_to_xy(cell))
    with pytest.raises(NotImplementedError, match="simulated"):
        env.rollout(torch.zeros(1, 2), torch.zeros(1, 512, 8))


def test_ant_controller_reaches_nearby_goal_cells() -> None:
    env = AntMazeEnv(horizon=200)
    rng = np.random.default_rng(0)
    reached = 0
    for _ in range(6):  # a free cell and its first neighbour, 4 m apart
        start = GRID.free_cells[int(rng.integers(len(GRID.free_cells)))]
        goal = next(iter(GRID.neighbours(start)))
        x0 = GRID.cell_to_xy(start)
        states, controls, ok = env.track_tour(x0, GRID.cell_to_xy(goal)[None], np.array([True]))
        assert states.shape == (201, 2) and controls.shape == (200, 8) and np.abs(controls).max() <= 1.0
        np.testing.assert_allclose(states[0], x0, atol=1e-9)
        depth = 0.5 - np.abs(states[-40:] - GRID.cell_to_xy(goal)).max(-1)
        reached += ok and depth.min() > 0  # in the goal cell by the end, and staying
    assert reached >= 4, f"the ant reached {reached} of 6 neighbouring cells"


@pytest.mark.heavy(12)
def test_every_stored_ant_demonstration_verifies(ant_data) -> None:
    manifest, specs, demos = load_dataset(ant_data)
    assert len(demos["spec_index"]) >= 2  # the controller fails some runs; at least a quarter kept
    assert demos["states"].shape[1:] == (513, 2) and demos["controls"].shape[1:] == (512, 8)
    assert len(manifest["stats"]["states"]["mean"]) == 2 and len(manifest["stats"]["controls"]["mean"]) == 8
    for r, index in enumerate(demos["spec_index"]):
        formula = parse(str(specs["formula"][specs["spec_index"] == index][0]))
        rho = robustness(formula, torch.as_tensor(demos["states"][r][None], dtype=torch.float64)).item()
        assert rho > 0 and rho == pytest.approx(demos["robustness"][r], abs=1e-5)


@pytest.mark.heavy(12)
def test_execute_follows_the_planned_xy(ant_data) -> None:
    demos = load_dataset(ant_data)[2]
    env = envs.make("antmaze")
    x0, plan, controls = (torch.as_tensor(demos[k][0]) for k in ("x0", "states", "controls"))
    executed = env.execute(x0, plan, controls)
    assert executed.shape == plan.shape and torch.allclose(executed[0], x0, atol=1e-6)
    assert (executed[-1] - plan[-1]).abs().max() < 0.5  # ends in the plan's last cell


@pytest.mark.parametrize("template", TEMPLATES)
def test_tasks_fit_the_ants_reach(template) -> None:
    env = envs.make("antmaze")
    assert env.maze.max_tour < envs.make("pointmaze").maze.max_tour  # the ant is slower
    for seed in range(10):
        task = env.sample_task(template, np.random.default_rng([5, seed]))
        start = GRID.xy_to_cell(task.x0)
        assert task.x0.shape == (2,) and GRID.is_free(start) and start not in task.cells
        assert len(plan_tour(task, GRID, start)[1]) - 1 <= env.maze.max_tour


def test_plans_are_executed_through_waypoints_about_a_cell_apart() -> None:
    xy = np.stack([np.linspace(0, 3, 61), np.zeros(61)], -1)  # 3 cells in steps of 0.05
    np.testing.assert_allclose(spaced_waypoints(xy, 0.75)[:, 0], [0.75, 1.5, 2.25, 3.0])
    np.testing.assert_allclose(spaced_waypoints(xy[:5], 0.75), xy[4:5])  # short: its end only
