"""eval.rank=feasible on the mazes: of the sampled plans, one whose own states satisfy and that
keeps out of the walls is executed before a more robust one through a wall (issue #44)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import torch

from ablate.config import compose
from ablate.config_rules import ConfigValueError
from ablate.evaluate import EvalSpec, _best_of_other_scores, evaluate, rank_plans
from ablate.methods import learned
from ablate.methods.base import Method, Plans
from ablate.methods.learned import Learned, LearnedConfig
from ablate.plan_quality import wall_shares
from ablate.stl import parse
from envs.linear import LinearEnv
from envs.maze import MazeGrid
from envs.pointmaze import PointMazeEnv

# the large maze's row 1 (y = 3): cells 1-4 free (x in [-5, -1)), cell 5 a wall (x in [-1, 0))
GOAL = "F[0,8] circle(-4.5, 3, 0.5)"  # the centre of cell (1, 1)
L = 9  # positions a plan: horizon 8


def path(x: list[float]) -> torch.Tensor:
    """A plan's states (L, 4) along row 1 at rest: x positions, y = 3."""
    states = torch.zeros(L, 4)
    states[:, 0], states[:, 1] = torch.tensor(x), 3.0
    return states


THROUGH_WALL = path([-0.5] * 4 + [-4.5] * 5)  # 4 of 9 in the wall, then deep in the goal: rho 0.5
CLEAR = path([-3.5] * 4 + [-4.2] * 5)         # free cells, ends inside the goal: rho 0.2
MISSES = path([-2.5] * L)                      # free cells, never in the goal: rho < 0
MISSES_IN_WALL = path([-0.5] * L)              # in the wall and never in the goal
PLANS = torch.stack([THROUGH_WALL, MISSES_IN_WALL, CLEAR, MISSES])


@dataclass(frozen=True)
class Exact(PointMazeEnv):
    """PointMaze whose 'simulator' executes a plan exactly as planned (no MuJoCo needed)."""

    def execute(self, x0, states, controls):
        return states


def ranked(rank: str) -> list[int]:
    env = Exact(horizon=L - 1)
    order = rank_plans(parse(GOAL), env, PLANS[0, 0], torch.zeros(len(PLANS), L - 1, 2), PLANS, rank).order
    return order.tolist()


def test_wall_shares_count_each_plans_positions_in_walls() -> None:
    shares = wall_shares(MazeGrid(), PLANS[..., :2])
    assert shares.tolist() == pytest.approx([4 / 9, 1.0, 0.0, 0.0])
    nan = PLANS[2:3, :, :2].clone()
    nan[0, 3] = float("nan")
    assert wall_shares(MazeGrid(), nan).item() == pytest.approx(1 / 9)  # a non-finite position counts as a wall


def test_robustness_takes_the_deepest_plan_and_feasible_the_one_out_of_the_walls() -> None:
    assert ranked("robustness")[0] == 0  # through the wall, rho 0.5
    assert ranked("feasible") == [2, 0, 3, 1]  # satisfying first (clear before through the wall), then fewer walls


def test_a_nan_plan_comes_last_under_feasible() -> None:
    env = Exact(horizon=L - 1)
    plans = torch.stack([path([float("nan")] * L), CLEAR])
    order = rank_plans(parse(GOAL), env, CLEAR[0], torch.zeros(2, L - 1, 2), plans, "feasible").order
    assert order.tolist() == [1, 0]


class Fixed(Method):
    """The four plans of PLANS, every time."""

    name = "fixed"

    def plan(self, formula, x0, generator, also_keep=None):
        return Plans(torch.zeros(len(PLANS), L - 1, 2), PLANS.clone())


def test_the_evaluation_executes_the_feasible_plan() -> None:
    env = Exact(horizon=L - 1)
    item = EvalSpec(0, GOAL, 0, "val", CLEAR[0].numpy())
    [deep] = evaluate(Fixed(), env, [item], progress=False)
    [clear] = evaluate(Fixed(), env, [item], progress=False, rank="feasible")
    assert deep["plan_in_obstacles"] == pytest.approx(4 / 9) and deep["best_rho"] == pytest.approx(0.5)
    assert clear["plan_in_obstacles"] == 0.0 and clear["best_rho"] == pytest.approx(0.2, abs=1e-6)
    assert clear["best_rho_predicted"] == deep["best_rho_predicted"]  # the best predicted states: any rank


class Pieces:
    """A planner drawing, in each piece of 5, through-the-wall, missing plans and CLEAR last."""

    device = torch.device("cpu")

    class encoder:  # noqa: N801 (the planner's encoder attribute)
        featurize = staticmethod(lambda formula: formula)
        collate = staticmethod(lambda items: items)
        to_device = staticmethod(lambda batch, device: batch)

    def sample(self, cond, x0, samples, steps, generator=None, formula=None, env=None, dtype=None):
        pick = torch.tensor([0, 1, 3, 0, 2])[:samples]
        return torch.zeros(samples, L - 1, 2), PLANS[pick]


@pytest.mark.parametrize("keep_feasible", [True, False])
def test_pieces_keep_the_feasible_best(monkeypatch, keep_feasible: bool) -> None:
    env, formula = Exact(horizon=L - 1), parse(GOAL)
    item = EvalSpec(0, GOAL, 0, "val", CLEAR[0].numpy())
    monkeypatch.setattr(learned, "SAMPLE_CHUNK", 5)
    monkeypatch.setattr(learned, "CHUNK_KEEP", 1)  # by robustness only a THROUGH_WALL plan stays of each piece
    config = LearnedConfig(samples=15, ode_steps=1, refine_steps=0, refine_keep=1, refine_lr=0.05,
                           refine_stop_rho=None, refine_check_every=5, precision="fp32")
    rank = "feasible" if keep_feasible else "robustness"
    plans = Learned(env, Pieces(), config).plan(formula, torch.as_tensor(item.x0), torch.Generator(),
                                                also_keep=_best_of_other_scores(formula, item, env, None, rank))
    assert len(plans.predicted) < 15
    best = rank_plans(formula, env, torch.as_tensor(item.x0), plans.controls, plans.predicted, "feasible").best
    assert torch.equal(plans.predicted[best], CLEAR) == keep_feasible  # kept only when the ranking asks for it


def test_feasible_is_refused_off_the_mazes() -> None:
    with pytest.raises(ConfigValueError, match="eval.rank=feasible: env linear has no walls"):
        compose(["env=linear", "eval.rank=feasible"])
    with pytest.raises(ConfigValueError, match=r"eval.rank=deepest: must be one of"):
        compose(["env=pointmaze", "eval.rank=deepest"])
    assert compose(["env=pointmaze", "eval.rank=feasible"]).eval.rank == "feasible"
    with pytest.raises(ValueError, match="needs a maze's walls"):
        rank_plans(parse(GOAL), LinearEnv(horizon=L - 1), torch.zeros(2), torch.zeros(1, L - 1, 2),
                   torch.zeros(1, L, 2), "feasible")


def test_positions_in_the_wall_are_those_the_grid_calls_walls() -> None:
    grid = MazeGrid()
    xy = PLANS[0, :, :2].numpy()
    assert [not grid.is_free(grid.xy_to_cell(p)) for p in xy] == [True] * 4 + [False] * 5
    assert np.isclose(wall_shares(grid, PLANS[:1, :, :2]).item(), 4 / 9)
