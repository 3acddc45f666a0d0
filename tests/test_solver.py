"""The gradient solver: solves easy tasks, reports exact robustness of feasible rollouts,
and gives each task the same answer whatever batch it is solved in."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import envs
from ablate.solver import SolverConfig, initial_controls, optimize, optimize_counted, solve
from ablate.stl import batch_robustness

SMALL = SolverConfig(starts=2, inits=4, iterations=100)


def tasks_for(env, template: str, seeds: range):
    rngs = [np.random.default_rng([7, s]) for s in seeds]
    return [env.sample_task(template, r) for r in rngs], rngs


def rngs_for(seeds: range):
    return [np.random.default_rng([7, s, 1]) for s in seeds]


def test_solves_easy_single_goal_linear_tasks() -> None:
    env = envs.make("linear")
    tasks, _ = tasks_for(env, "single", range(20))
    sol = solve(env, tasks, rngs_for(range(20)), SMALL)
    solved = (sol.robustness > 0).any(1).float().mean().item()
    assert solved >= 0.9, f"solved {solved:.2f} of easy single-goal tasks"


@pytest.mark.parametrize("name", sorted(n for n, cls in envs.ENVS.items() if not cls.simulated))
def test_solution_is_the_exact_score_of_a_feasible_rollout(name) -> None:
    env = envs.make(name)
    tasks, _ = tasks_for(env, "multi", range(4))
    sol = solve(env, tasks, rngs_for(range(4)), SolverConfig(starts=3, inits=2, iterations=20))
    S, K, T = 4, 3, env.horizon
    assert sol.controls.shape == (S, K, T, env.control_dim) and sol.states.shape == (S, K, T + 1, env.state_dim)
    assert (sol.controls.abs() <= torch.tensor(env.control_limit, dtype=torch.float64)).all()
    # the first start state of every task is the task's own x0 (as float32)
    for task, x0 in zip(tasks, sol.x0[:, 0]):
        np.testing.assert_array_equal(x0.numpy(), task.x0.astype(np.float32))
    states = env.rollout(sol.x0.flatten(0, 1), sol.controls.flatten(0, 1)).view(S, K, T + 1, -1)
    torch.testing.assert_close(states, sol.states, rtol=0, atol=0)
    rho = batch_robustness([t.formula for t in tasks], env.positions(states))
    torch.testing.assert_close(rho, sol.robustness, rtol=0, atol=0)


def test_a_task_gets_the_same_answer_alone_or_in_a_batch() -> None:
    env = envs.make("linear")
    config = SolverConfig(starts=2, inits=2, iterations=30, stop_starts=1, check_every=5)
    tasks, _ = tasks_for(env, "sequential", range(5))
    together = solve(env, tasks, rngs_for(range(5)), config)
    alone = solve(env, tasks[3:4], rngs_for(range(3, 4)), config)
    torch.testing.assert_close(alone.controls[0], together.controls[3], rtol=0, atol=0)
    torch.testing.assert_close(alone.robustness[0], together.robustness[3], rtol=0, atol=0)


def test_early_stop_keeps_solutions_that_met_the_threshold() -> None:
    env = envs.make("linear")
    tasks, _ = tasks_for(env, "single", range(8))
    config = SolverConfig(starts=2, inits=4, iterations=100, stop_starts=2, stop_rho=0.2)
    sol = solve(env, tasks, rngs_for(range(8)), config)
    stopped = (sol.robustness >= 0.2 - 1e-4).all(1)
    assert stopped.float().mean() >= 0.75  # most easy tasks reach the threshold and stop there
    full = solve(env, tasks, rngs_for(range(8)), SolverConfig(starts=2, inits=4, iterations=100))
    # running every task to the end can only help the margin of the kept trajectory
    assert (full.robustness > 0).any(1).sum() >= (sol.robustness > 0).any(1).sum() - 1


def test_optimize_counts_each_tasks_steps_up_to_its_stop() -> None:
    env = envs.make("linear")
    tasks, _ = tasks_for(env, "single", range(6))
    x0 = torch.as_tensor(np.stack([t.x0 for t in tasks]), dtype=torch.float32)[:, None].expand(-1, 4, -1)
    z0 = 0.1 * torch.randn((6, 4, env.horizon, 2), generator=torch.Generator().manual_seed(0))
    formulas = [t.formula for t in tasks]
    plain = SolverConfig(starts=1, inits=4, iterations=40)
    z, steps = optimize_counted(env, formulas, x0, z0, plain)
    assert steps.tolist() == [40] * 6
    torch.testing.assert_close(z, optimize(env, formulas, x0, z0, plain), rtol=0, atol=0)
    stop = SolverConfig(starts=1, inits=4, iterations=40, stop_starts=1, stop_rho=0.05, check_every=1)
    z, steps = optimize_counted(env, formulas, x0, z0, stop)
    rho = batch_robustness(formulas, env.positions(env.rollout(x0.flatten(0, 1), env.squash(z).flatten(0, 1))
                                                   .view(6, 4, env.horizon + 1, -1))).amax(-1)
    assert (steps < 40).any() and ((steps == 40) | (rho >= 0.05)).all()  # a task that stopped is there
    for i in torch.nonzero(steps < 40).flatten().tolist():  # ... and was not there a step earlier
        before, _ = optimize_counted(env, formulas[i:i + 1], x0[i:i + 1], z0[i:i + 1], plain, iterations=int(steps[i]) - 1)
        rho_before = batch_robustness(formulas[i:i + 1], env.positions(env.rollout(
            x0[i], env.squash(before[0]))).view(1, 4, env.horizon + 1, -1)).amax()
        assert rho_before < 0.05


def test_solving_on_the_cpu_device_is_the_default() -> None:
    env = envs.make("linear")
    config = SolverConfig(starts=2, inits=2, iterations=20, stop_starts=1, check_every=5)
    tasks, _ = tasks_for(env, "multi", range(3))
    default = solve(env, tasks, rngs_for(range(3)), config)
    explicit = solve(env, tasks, rngs_for(range(3)), config, device="cpu")
    for a, b in zip((default.x0, default.controls, default.states, default.robustness),
                    (explicit.x0, explicit.controls, explicit.states, explicit.robustness)):
        assert b.device.type == "cpu"
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_optimize_refuses_tensors_on_two_devices() -> None:
    env = envs.make("linear")
    tasks, _ = tasks_for(env, "single", range(1))
    x0 = torch.zeros(1, 2, 2, device="meta")
    z0 = torch.zeros(1, 2, env.horizon, 2)
    with pytest.raises(ValueError, match="x0_all is on meta, z0 on cpu; put both on one device"):
        optimize(env, [tasks[0].formula], x0, z0, SolverConfig(starts=1, inits=2, iterations=1))


def test_initial_controls_per_step_by_default_and_linear_between_knots() -> None:
    shape = (3, 10, 2)
    plain = initial_controls(np.random.default_rng(5), shape, SolverConfig(init_scale=0.3))
    assert np.array_equal(plain, np.random.default_rng(5).normal(0.0, 0.3, shape))  # as before the knots
    curve = initial_controls(np.random.default_rng(5), shape, SolverConfig(init_scale=0.3, init_knots=4))
    knots = np.random.default_rng(5).normal(0.0, 0.3, (3, 4, 2))  # at steps 0, 3, 6 and 9 of 10
    assert np.allclose(curve[:, [0, 3, 6, 9]], knots)
    assert np.allclose(curve[:, 1], knots[:, 0] + (knots[:, 1] - knots[:, 0]) / 3)
    flat = initial_controls(np.random.default_rng(5), shape, SolverConfig(init_knots=1))
    assert np.allclose(flat, flat[:, :1])  # one knot: a constant control
