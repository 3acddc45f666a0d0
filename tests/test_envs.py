"""Environments: the registry; for the planar torch envs (Linear, Dubins) dynamics against
closed forms and a step-by-step loop, limits, gradients, task sampling and drawing. The maze
and Panda envs have their own files (test_maze.py, test_pointmaze.py, test_antmaze.py,
test_panda.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import envs
from ablate.stl import Atom, parse
from ablate.stl.templates import TEMPLATES
from ablate.stl.polarity import atom_polarity

ENV_NAMES = ["dubins", "linear"]  # the planar envs with torch dynamics


def test_registry_lists_every_env_and_rejects_unknown_names() -> None:
    assert sorted(envs.ENVS) == ["antmaze", "dubins", "linear", "panda", "pointmaze"]
    for name in envs.ENVS:
        assert envs.make(name).name == name  # builds without its simulator being started
    for name in ENV_NAMES:
        env = envs.make(name)
        assert env.horizon == 64 and env.dt == 0.5 and not env.simulated
    with pytest.raises(ValueError, match=r"unknown env 'mujoco'; choose one of antmaze, dubins, linear, panda"):
        envs.make("mujoco")


def step_by_step(env, x0: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Independent reference: the appendix equations applied one step at a time."""
    u = env.clip_controls(u)
    xs = [x0]
    for t in range(u.shape[1]):
        x, ut = xs[-1], u[:, t]
        if env.name == "linear":
            xs.append(x + ut * env.dt)
        else:
            px, py, th, v = x.unbind(-1)
            xs.append(torch.stack([px + v * torch.cos(th) * env.dt, py + v * torch.sin(th) * env.dt,
                                   th + ut[:, 0] * env.dt, v + ut[:, 1] * env.dt], -1))
    return torch.stack(xs, 1)


@pytest.mark.parametrize("name", ENV_NAMES)
def test_rollout_matches_the_step_by_step_equations(name) -> None:
    env = envs.make(name)
    g = torch.Generator().manual_seed(0)
    x0 = torch.randn(5, env.state_dim, generator=g, dtype=torch.float64)
    u = torch.randn(5, env.horizon, env.control_dim, generator=g, dtype=torch.float64) * 1.5
    states = env.rollout(x0, u)
    assert states.shape == (5, env.horizon + 1, env.state_dim)
    torch.testing.assert_close(states, step_by_step(env, x0, u), rtol=1e-10, atol=1e-10)
    torch.testing.assert_close(states[:, 0], x0)
    assert env.positions(states).shape == (5, env.horizon + 1, 2)


def test_linear_closed_form() -> None:
    env = envs.make("linear")
    x0 = torch.tensor([[1.0, -2.0]], dtype=torch.float64)
    u = torch.tensor([0.5, -0.25], dtype=torch.float64).expand(1, 64, 2)
    states = env.rollout(x0, u)
    t = torch.arange(65, dtype=torch.float64)[:, None]
    torch.testing.assert_close(states[0], x0 + t * 0.5 * torch.tensor([0.5, -0.25], dtype=torch.float64))


def test_dubins_closed_form_on_a_turn() -> None:
    """Constant turn rate w and no acceleration: theta_t = th0 + w dt t, and
    x_T = x0 + v dt sum_{t<T} cos(theta_t), a geometric sum with a closed form."""
    env = envs.make("dubins")
    th0, v, w, dt, T = 0.3, 0.8, 0.6, env.dt, env.horizon
    x0 = torch.tensor([[1.0, 2.0, th0, v]], dtype=torch.float64)
    u = torch.tensor([w, 0.0], dtype=torch.float64).expand(1, T, 2)
    states = env.rollout(x0, u)[0]
    d = w * dt
    for n in (1, 7, T):  # after n steps
        ratio = math.sin(n * d / 2) / math.sin(d / 2)
        mid = th0 + (n - 1) * d / 2
        assert states[n, 0].item() == pytest.approx(1.0 + v * dt * ratio * math.cos(mid), abs=1e-12)
        assert states[n, 1].item() == pytest.approx(2.0 + v * dt * ratio * math.sin(mid), abs=1e-12)
        assert states[n, 2].item() == pytest.approx(th0 + n * d, abs=1e-12)
        assert states[n, 3].item() == pytest.approx(v, abs=1e-12)


def test_dubins_closed_form_straight_acceleration() -> None:
    """No turn, constant acceleration a: v_t = v0 + a dt t and x_n = x0 + dt sum_{t<n} v_t."""
    env = envs.make("dubins")
    v0, a, dt = 0.2, 0.5, env.dt
    x0 = torch.tensor([[0.0, 0.0, 0.0, v0]], dtype=torch.float64)
    states = env.rollout(x0, torch.tensor([0.0, a], dtype=torch.float64).expand(1, 64, 2))[0]
    for n in (1, 10, 64):
        assert states[n, 0].item() == pytest.approx(dt * (n * v0 + a * dt * n * (n - 1) / 2), abs=1e-12)
        assert states[n, 1].item() == pytest.approx(0.0, abs=1e-12)
        assert states[n, 3].item() == pytest.approx(v0 + a * dt * n, abs=1e-12)


@pytest.mark.parametrize("name", ENV_NAMES)
def test_control_limits_hold_in_every_rollout(name) -> None:
    env = envs.make(name)
    x0 = torch.zeros(3, env.state_dim, dtype=torch.float64)
    huge = torch.full((3, env.horizon, env.control_dim), 7.0, dtype=torch.float64)
    at_limit = torch.ones_like(huge) * torch.tensor(env.control_limit, dtype=torch.float64)
    torch.testing.assert_close(env.rollout(x0, huge), env.rollout(x0, at_limit))
    torch.testing.assert_close(env.rollout(x0, -huge), env.rollout(x0, -at_limit))
    z = torch.randn(3, env.horizon, env.control_dim) * 10
    assert (env.squash(z).abs() <= torch.tensor(env.control_limit)).all()


@pytest.mark.parametrize("name", ENV_NAMES)
def test_rollout_gradients_match_finite_differences(name) -> None:
    env = envs.make(name)
    g = torch.Generator().manual_seed(1)
    x0 = torch.randn(2, env.state_dim, generator=g, dtype=torch.float64, requires_grad=True)
    u = (torch.rand(2, 8, env.control_dim, generator=g, dtype=torch.float64) - 0.5).requires_grad_()
    short = type(env)(horizon=8)
    assert torch.autograd.gradcheck(lambda a, b: short.rollout(a, b), (x0, u))


@pytest.mark.parametrize("name", ENV_NAMES)
def test_sample_task_is_reproducible_and_starts_clear(name) -> None:
    env = envs.make(name)
    for template in TEMPLATES:
        a = env.sample_task(template, np.random.default_rng(11))
        b = env.sample_task(template, np.random.default_rng(11))
        assert a == b and np.array_equal(a.x0, b.x0) and a.template == template
        assert a.x0.shape == (env.state_dim,)
        for atom in (n for n in a.formula.walk() if isinstance(n, Atom)):
            assert np.linalg.norm(a.x0[:2] - np.array(atom.center)) - atom.r >= 1.05 - 1e-9
    if name == "dubins":
        states = np.stack([env.sample_task("single", np.random.default_rng(s)).x0 for s in range(200)])
        assert np.all(np.abs(states[:, 2]) <= math.pi) and np.all((0 <= states[:, 3]) & (states[:, 3] <= 1))
        assert states[:, 2].std() > 1.0  # headings spread over the circle


def test_atom_polarity_tells_goals_from_obstacles() -> None:
    f = parse("!circle(0, 0, 1) U[0,9] circle(2, 2, 1) & F[0,9] circle(0, 0, 1) & G[0,9] !box(3, 3, 1)")
    pol = atom_polarity(f)
    assert pol == {parse("circle(0, 0, 1)"): False, parse("circle(2, 2, 1)"): False,
                   parse("box(3, 3, 1)"): True}


@pytest.mark.parametrize("name", ENV_NAMES)
def test_draw_puts_every_object_and_path_on_the_axis(name) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env = envs.make(name)
    task = env.sample_task("partial", np.random.default_rng(2))
    x0 = torch.tensor(task.x0)[None].expand(3, -1)
    states = env.rollout(x0, torch.zeros(3, env.horizon, env.control_dim, dtype=torch.float64))
    fig, ax = plt.subplots()
    env.draw(ax, task.formula, states, x0=task.x0, title="t")
    n_atoms = len({n for n in task.formula.walk() if isinstance(n, Atom)})
    assert len(ax.patches) == n_atoms
    assert len(ax.lines) == 2 * 3 + 1  # a path and its start dot per trajectory, then x0
    plt.close(fig)
