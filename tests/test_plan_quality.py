"""Plan quality on hand-made plans: a straight path, a scatter, a path through a wall, and
the measures as the evaluation records them (issue #44)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
import torch

from ablate.evaluate import EvalSpec, evaluate, summarize
from ablate.methods.base import Method, Plans
from ablate.plan_quality import COLUMNS, gap, in_obstacles, in_walls, longest_step, plan_quality
from ablate.stl import parse
from envs.linear import LinearEnv
from envs.maze import MazeGrid
from envs.pointmaze import PointMazeEnv

GRID = MazeGrid()  # the large maze: 9 x 12 cells of side 1, centred on the origin


def row1(x: list[float]) -> np.ndarray:
    """Positions on the centre line of the maze's row 1 (y = 3.0): (L, 2)."""
    return np.stack([np.asarray(x, dtype=float), np.full(len(x), 3.0)], axis=1)


# row 1 of the large maze: cells 1-4 free (x in [-5, -1)), 5 a wall (x in [-1, 0)), 6-10 free
STRAIGHT = row1([-4.5 + 0.25 * k for k in range(13)])  # cell (1, 1) to (1, 4), steps of 0.25
THROUGH_WALL = row1([-1.5 + 0.25 * k for k in range(9)])  # (1, 4) to (1, 6): 4 of 9 in cell (1, 5)
SCATTER = np.array([[-4.5, 3.0], [4.5, -3.0]] * 5)  # cell (1, 1) and (7, 10) in turn


def test_a_straight_path_has_short_steps_and_none_in_walls() -> None:
    assert longest_step(STRAIGHT) == pytest.approx(0.25)
    assert not in_walls(GRID, STRAIGHT).any()


def test_a_scatter_has_long_steps() -> None:
    assert longest_step(SCATTER) == pytest.approx(math.hypot(9.0, 6.0))
    assert not in_walls(GRID, SCATTER).any()  # both cells free: a scatter is found by its steps


def test_a_path_through_a_wall_is_counted_in_it() -> None:
    wall = in_walls(GRID, THROUGH_WALL)
    np.testing.assert_array_equal(wall, [False, False, True, True, True, True, False, False, False])
    assert longest_step(THROUGH_WALL) == pytest.approx(0.25)


def test_in_walls_agrees_with_the_grid_cell_by_cell() -> None:
    xy = np.random.default_rng(0).uniform([-7.0, -5.5], [7.0, 5.5], size=(500, 2))  # some outside the maze
    expected = [not GRID.is_free(GRID.xy_to_cell(p)) for p in xy]
    np.testing.assert_array_equal(in_walls(GRID, xy), expected)
    assert 0 < np.mean(expected) < 1


def test_obstacles_are_the_specifications_negated_atoms() -> None:
    formula = parse("G[0,10] !circle(0, 0, 1) & F[0,10] box(3, 0, 1)")
    xy = np.stack([np.arange(11) * 0.5 - 2.0, np.zeros(11)], axis=1)  # x = -2 .. 3
    inside = in_obstacles(formula, xy)
    np.testing.assert_array_equal(inside, np.abs(xy[:, 0]) < 1)  # the goal box at x = 3 is not one
    assert inside.sum() == 3
    assert in_obstacles(parse("F[0,10] box(3, 0, 1)"), xy) is None  # no obstacle: no share


def test_gap_is_the_distance_between_plan_and_execution() -> None:
    assert gap(STRAIGHT, STRAIGHT + [0.3, 0.4]) == pytest.approx((0.5, 0.5))
    moved = STRAIGHT.copy()
    moved[5, 1] += 2.0
    assert gap(STRAIGHT, moved) == pytest.approx((2.0 / len(STRAIGHT), 2.0))


def test_a_non_finite_plan_has_no_measures() -> None:
    plan = torch.zeros(5, 2)
    plan[2, 0] = float("nan")
    assert plan_quality(LinearEnv(), parse("F[0,4] box(3, 0, 1)"), plan, torch.zeros(5, 2)) == dict.fromkeys(COLUMNS)


class Offset(Method):
    """One plan: constant controls; its predicted states are the rollout moved by ``shift``."""

    name = "offset"

    def __init__(self, env, controls: torch.Tensor, shift: tuple[float, float]) -> None:
        self.env, self.controls, self.shift = env, controls, torch.tensor(shift)

    def plan(self, formula, x0, generator, also_keep=None):
        rollout = self.env.rollout(x0[None], self.controls[None])
        return Plans(self.controls[None], rollout + self.shift)


def test_evaluation_rows_carry_the_measures_off_the_mazes() -> None:
    env = LinearEnv(horizon=10)
    controls = torch.tensor([[1.0, 0.0]]).repeat(10, 1)  # 0.5 a step along x, from x = -2.5
    item = EvalSpec(0, "G[0,10] !circle(0, 0, 1) & F[0,10] box(2.5, 0, 1)", 0, "val", np.array([-2.5, 0.0], np.float32))
    [row] = evaluate(Offset(env, controls, (0.0, 0.0)), env, [item], progress=False)
    assert row["plan_longest_step"] == pytest.approx(0.5) and row["plan_gap_max"] == pytest.approx(0.0)
    assert row["plan_in_obstacles"] == pytest.approx(3 / 11)  # x = -0.5, 0, 0.5 of -2.5 .. 2.5
    [moved] = evaluate(Offset(env, controls, (0.0, 3.0)), env, [item], progress=False)
    assert moved["plan_gap_mean"] == pytest.approx(3.0) and moved["plan_in_obstacles"] == 0.0
    summary = summarize([row, moved])["val"]
    assert summary["plan_longest_step_median"] == pytest.approx(0.5)
    assert summary["plan_in_obstacles_mean"] == pytest.approx(1.5 / 11)
    assert summary["plan_gap_mean"] == pytest.approx(1.5)


@dataclass(frozen=True)
class Drifting(PointMazeEnv):
    """PointMaze whose 'simulator' executes a plan 0.6 cells below it (no MuJoCo needed)."""

    def execute(self, x0, states, controls):
        return states + torch.tensor([0.0, -0.6, 0.0, 0.0])


class Fixed(Method):
    """One plan: THROUGH_WALL as the predicted positions, at rest."""

    name = "fixed"

    def plan(self, formula, x0, generator, also_keep=None):
        states = torch.zeros(1, len(THROUGH_WALL), 4)
        states[0, :, :2] = torch.as_tensor(THROUGH_WALL)
        return Plans(torch.zeros(1, len(THROUGH_WALL) - 1, 2), states)


def test_evaluation_rows_carry_the_measures_on_a_maze() -> None:
    env = Drifting(horizon=len(THROUGH_WALL) - 1)
    item = EvalSpec(0, "F[0,8] box(0.5, 3, 1)", 0, "val", np.array([-1.5, 3.0, 0.0, 0.0], np.float32))
    [row] = evaluate(Fixed(), env, [item], progress=False)
    assert row["satisfied_predicted"] and not row["satisfied"]  # executed 0.6 below: outside the box
    assert row["plan_in_obstacles"] == pytest.approx(4 / 9)
    assert row["plan_longest_step"] == pytest.approx(0.25)
    assert row["plan_gap_mean"] == pytest.approx(0.6) and row["plan_gap_max"] == pytest.approx(0.6)
