"""The env hooks other environments build on: a solver penalty, a feasibility filter on
demonstrations, and simulated envs that are scored on the executed plan."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest
import torch

import envs
from ablate.data.generate import DataConfig, generate_shard
from ablate.evaluate import EvalSpec, evaluate
from ablate.methods import make
from ablate.methods.base import Method, Plans
from ablate.solver import SolverConfig, solve
from ablate.stl import parse, robustness
from envs.base import ENVS, Task
from envs.linear import LinearEnv

GOAL = parse("F[0,63] circle(2, 2, 0.8)")
X0 = np.array([-3.0, -3.0])


@dataclass(frozen=True)
class StayLeft(LinearEnv):
    """Linear, with a solver penalty for x > 0."""

    name: ClassVar[str] = "linear-stay-left"

    def penalty(self, formulas, states, controls):
        return 100.0 * torch.relu(states[..., 0]).mean(-1)


@dataclass(frozen=True)
class KeepLeft(LinearEnv):
    """Linear, where only trajectories with x <= 1 throughout may be stored."""

    name: ClassVar[str] = "linear-keep-left"

    def feasible(self, states, controls):
        return states[..., 0].amax(-1) <= 1.0


@dataclass(frozen=True)
class Shifted(LinearEnv):
    """A 'simulated' Linear: executing a plan moves it by +5 in y (a bad tracker)."""

    name: ClassVar[str] = "linear-shifted"
    simulated: ClassVar[bool] = True

    def execute(self, x0, states, controls):
        return states + states.new_tensor([0.0, 5.0])


def test_solver_adds_the_env_penalty() -> None:
    config = SolverConfig(starts=1, inits=4, iterations=60)
    task = Task(GOAL, "single", X0)
    plain = solve(LinearEnv(), [task], [np.random.default_rng(0)], config)
    penalised = solve(StayLeft(), [task], [np.random.default_rng(0)], config)
    assert plain.robustness.item() > 0  # the goal at x = 2 is reachable without the penalty
    assert penalised.states[..., 0].max() < plain.states[..., 0].max() - 0.5


def test_infeasible_solutions_are_not_stored(monkeypatch, tmp_path) -> None:
    config = DataConfig(env="linear", n_specs=8, shard_size=8, out=str(tmp_path),
                        solver=SolverConfig(starts=2, inits=2, iterations=40))
    plain = generate_shard(config, 0)
    monkeypatch.setitem(ENVS, KeepLeft.name, KeepLeft)
    left = generate_shard(DataConfig(**{**config.__dict__, "env": KeepLeft.name}), 0)
    right = plain.demos["states"][..., 0].max(-1) > 1.0
    assert right.any() and (~right).any()  # the filter has work to do, and leaves some
    assert (left.demos["states"][..., 0].max(-1) <= 1.0).all()
    np.testing.assert_array_equal(left.demos["states"], plain.demos["states"][~right])


class Fixed(Method):
    """Two plans: the first predicted to reach the goal, the second not."""

    name = "fixed"

    def plan(self, formula, x0, generator, also_keep=None):
        env = LinearEnv()
        good = torch.full((1, env.horizon, 2), 5.0 / env.horizon / env.dt * 1.0)
        controls = torch.cat([good, -good])
        return Plans(controls, env.rollout(x0[None].expand(2, -1), controls))


def test_simulated_env_selects_by_plan_and_scores_the_execution() -> None:
    item = EvalSpec(0, "F[0,64] circle(2, 2, 0.8)", 0, "val", X0.astype(np.float32))
    [plain] = evaluate(Fixed(), LinearEnv(), [item], progress=False)
    [shifted] = evaluate(Fixed(), Shifted(), [item], progress=False)
    assert plain["satisfied"] and shifted["satisfied_predicted"]
    assert shifted["best_rho_predicted"] == pytest.approx(plain["best_rho"])
    plan = Fixed().plan(None, torch.as_tensor(X0, dtype=torch.float32), None).predicted[0]
    expected = robustness(parse(item.formula), plan[None] + torch.tensor([0.0, 5.0])).item()
    assert shifted["best_rho"] == pytest.approx(expected) and not shifted["satisfied"]


def test_methods_that_need_dynamics_refuse_a_simulated_env() -> None:
    for name in ("grad", "grad_lite", "cem"):
        with pytest.raises(ValueError, match="simulated env 'linear-shifted'"):
            make(name, Shifted())
    assert make("grad", envs.make("linear")).needs_dynamics
