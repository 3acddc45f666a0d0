"""The Franka Panda env: FK against pybullet and finite differences, joint limits, scene
sampling, solver terms, demonstrations that verify, a tiny fit + eval, and rendering."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest
import torch

import envs
from ablate.solver import SolverConfig, solve
from ablate.stl import Atom, parse, robustness
from ablate.stl.templates import TEMPLATES
from envs.base import Task

HAVE_EXTRA = all(importlib.util.find_spec(m) for m in ("pybullet", "pybullet_data", "pytorch_kinematics"))
needs_extra = pytest.mark.skipif(not HAVE_EXTRA, reason='needs pip install -e ".[panda]"')
SMALL = ["encoder.hidden=16", "encoder.out_dim=16", "model.dim=8", "model.x0_dim=8"]
# pybullet link index of each of envs.panda.FRAMES (joint i moves link i)
PYBULLET_LINK = {"panda_link3": 2, "panda_link4": 3, "panda_link5": 4, "panda_link7": 6,
                 "panda_hand": 8, "panda_grasptarget": 11}


def random_configs(n: int, seed: int) -> torch.Tensor:
    from envs.panda import Q_LOWER, Q_UPPER

    g = torch.Generator().manual_seed(seed)
    lower, upper = torch.tensor(Q_LOWER, dtype=torch.float64), torch.tensor(Q_UPPER, dtype=torch.float64)
    return lower + (upper - lower) * torch.rand(n, 7, generator=g, dtype=torch.float64)


@needs_extra
def test_fk_matches_pybullet_link_states() -> None:
    import pybullet as p

    from envs.panda import BASE, FRAMES, Q_START, START_EE, frame_positions, pk_frame_positions, urdf_path

    q = random_configs(16, seed=0)
    ours, theirs = frame_positions(q), pk_frame_positions(q)
    client = p.connect(p.DIRECT)
    try:
        arm = p.loadURDF(urdf_path(), BASE, useFixedBase=True, physicsClientId=client)
        for row, config in enumerate(q.tolist()):
            for j, angle in enumerate(config):
                p.resetJointState(arm, j, angle, physicsClientId=client)
            for k, name in enumerate(FRAMES):
                state = p.getLinkState(arm, PYBULLET_LINK[name], computeForwardKinematics=True,
                                       physicsClientId=client)
                world = torch.tensor(state[4], dtype=torch.float64)  # the URDF link frame
                torch.testing.assert_close(ours[row, k], world, rtol=0, atol=1e-6)
                torch.testing.assert_close(theirs[row, k], world, rtol=0, atol=1e-6)
    finally:
        p.disconnect(client)
    start = frame_positions(torch.tensor(Q_START, dtype=torch.float64))[-1]
    torch.testing.assert_close(start, torch.tensor(START_EE, dtype=torch.float64), rtol=0, atol=1e-4)
    assert ours.std(0).min() > 0.05  # the configurations do move every frame


@needs_extra
def test_fk_gradients_match_finite_differences() -> None:
    from envs.panda import frame_positions

    q = random_configs(3, seed=1).requires_grad_()
    assert torch.autograd.gradcheck(frame_positions, (q,))
    env = envs.make("panda")
    states = random_configs(8, seed=2).view(2, 4, 7).requires_grad_()
    assert torch.autograd.gradcheck(env.positions, (states,))


@needs_extra
def test_joint_limits_hold_in_every_rollout() -> None:
    from envs.panda import Q_LOWER, Q_UPPER

    env = envs.make("panda")
    g = torch.Generator().manual_seed(3)
    x0 = torch.tensor(np.stack([env.start_state(None, np.random.default_rng(s)) for s in range(6)]))
    push = torch.randn(6, 1, 7, generator=g, dtype=torch.float64).sign()  # each joint one way
    u = 50 * (push + torch.randn(6, env.horizon, 7, generator=g, dtype=torch.float64))
    states = env.rollout(x0, u)
    lower, upper = torch.tensor(Q_LOWER, dtype=torch.float64), torch.tensor(Q_UPPER, dtype=torch.float64)
    assert ((states >= lower) & (states <= upper)).all()
    assert (states == upper).any() and (states == lower).any()  # the limits were hit
    # the step-by-step reference: q += clip(u) dt, then clamp
    q, ref = x0, [x0]
    for t in range(env.horizon):
        q = torch.minimum(torch.maximum(q + env.clip_controls(u[:, t]) * env.dt, lower), upper)
        ref.append(q)
    torch.testing.assert_close(states, torch.stack(ref, 1), rtol=0, atol=1e-12)


@needs_extra
def test_tasks_are_reproducible_on_the_table_and_clear_of_the_start() -> None:
    from envs.panda import REACH, TABLE_TOP, UNIT, _start_points

    env = envs.make("panda")
    points, radii = _start_points()
    heights = {"cube": [], "sphere": []}
    for seed in range(12):
        for template in TEMPLATES:
            a, b = (env.sample_task(template, np.random.default_rng(seed)) for _ in range(2))
            assert a == b and np.array_equal(a.x0, b.x0) and a.x0.shape == (7,)
            for atom in {n for n in a.formula.walk() if isinstance(n, Atom)}:
                center = np.array(atom.center)
                assert REACH[0] - 1e-3 <= np.hypot(*center[:2]) * UNIT <= REACH[1] + 1e-3
                bottom = center[2] - (atom.side / 2 if atom.kind == "cube" else atom.r)
                heights[atom.kind].append(bottom - TABLE_TOP / UNIT)
                gap = np.linalg.norm(points - center, axis=-1) - radii - atom.bounding_radius
                assert gap.min() > 0
    cubes, spheres = np.array(heights["cube"]), np.array(heights["sphere"])
    assert np.abs(cubes).max() < 1e-3  # goal cubes rest on the table
    on_table = np.abs(spheres) < 1e-3
    assert 0.25 < on_table.mean() < 0.75 and spheres.max() > 1.0  # and spheres in mid-air


@needs_extra
def test_penalties_see_limits_the_table_and_obstacle_spheres() -> None:
    from envs.panda import Q_START, Q_UPPER, frame_positions

    env = envs.make("panda")
    start = torch.tensor(Q_START, dtype=torch.float64).expand(1, 65, 7)
    u = torch.zeros(1, 64, 7, dtype=torch.float64)
    assert env.body_penalty(start).item() == 0 and env.feasible(start, u).all()
    near_limit = start.clone()
    near_limit[..., 0] = Q_UPPER[0] - 0.01
    assert env.body_penalty(near_limit).item() > 0 and env.feasible(near_limit, u).all()
    elbow = frame_positions(start[0, 0])[1] / 0.1  # panda_link4, in STL units
    formula = parse(f"F[0,63] cube(5, 0, 6.7, 0.8) & G[0,63] !sphere({elbow[0]}, {elbow[1]}, {elbow[2]}, 0.5)")
    assert env.penalty([formula], start, u).item() > env.body_penalty(start).item() + 1
    far = parse("F[0,63] cube(5, 0, 6.7, 0.8) & G[0,63] !sphere(-5, 0, 9, 0.5)")
    assert env.penalty([far], start, u).item() == 0
    low = start.clone()
    low[..., 1], low[..., 3] = 1.7, -1.0  # shoulder down: the forearm and hand go through the table
    assert not env.feasible(low, u).any() and env.body_penalty(low).item() > 0


@needs_extra
def test_solver_solves_an_easy_single_goal() -> None:
    from envs.panda import TABLE_TOP, UNIT

    env = envs.make("panda")
    goal = parse(f"F[10,63] cube(5, 2, {TABLE_TOP / UNIT + 0.4}, 0.8)")
    rng = np.random.default_rng(0)
    task = Task(goal, "single", env.start_state(None, rng))
    sol = solve(env, [task], [rng], SolverConfig(starts=2, inits=4, iterations=80))
    assert (sol.robustness > 0).all()
    assert env.feasible(sol.states[0], sol.controls[0]).all()
    cube = goal.child  # the arm had to move: its start is outside the cube
    assert robustness(cube, env.positions(sol.states[0, :, :1])).max() < 0


@needs_extra
def test_every_stored_demonstration_verifies(panda_data) -> None:
    from ablate.data.shards import load_dataset

    manifest, specs, demos = load_dataset(panda_data)
    env = envs.make("panda")
    assert len(demos["spec_index"]) >= 4 and manifest["settings"]["env"] == "panda"
    assert sum(r["solved"] for r in manifest["templates"].values()) >= 3
    formulas = dict(zip(specs["spec_index"].tolist(), specs["formula"]))
    x0 = torch.tensor(demos["x0"], dtype=torch.float64)
    controls = torch.tensor(demos["controls"], dtype=torch.float64)
    states = env.rollout(x0, controls)
    torch.testing.assert_close(states, torch.tensor(demos["states"], dtype=torch.float64), rtol=0, atol=1e-5)
    assert env.feasible(states, controls).all()  # limits and table clearance
    for row, index in enumerate(demos["spec_index"].tolist()):
        rho = robustness(parse(formulas[index]), env.positions(states[row : row + 1])).item()
        assert rho > 0 and rho == pytest.approx(demos["robustness"][row], abs=1e-5)


@needs_extra
def test_tiny_fit_and_eval_end_to_end(panda_data, tmp_path, capsys) -> None:
    from ablate.cli import main

    run_dir = tmp_path / "run"
    args = ["fit", "env=panda", f"data.path={panda_data}", f"run.dir={run_dir}", "trainer.max_epochs=1",
            "logger.wandb=disabled", "eval.n_specs=2", "eval.samples=4", "eval.ode_steps=2",
            "trainer.batch_size=8", *SMALL]
    assert main(args) == 0
    assert "train: satisfaction" in capsys.readouterr().out
    results = json.loads((run_dir / "results.json").read_text())
    for split in results["metrics"]:
        m = results["metrics"][split]
        assert m["n_specs"] >= 1 and 0 <= m["satisfaction"] <= 1 and m["seconds_median"] > 0


@needs_extra
def test_rendering_shows_the_arm_goals_and_obstacles(tmp_path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from envs.panda_scene import render

    env = envs.make("panda")
    formula = parse("F[0,63] cube(5, 2, 6.65, 0.8) & G[0,63] !sphere(4, -3, 8, 0.8)")
    x0 = torch.tensor(env.start_state(None, np.random.default_rng(0)))
    states = env.rollout(x0[None].expand(2, -1), 0.5 * torch.ones(2, 64, 7, dtype=torch.float64))
    image = render(formula, states[0, ::21].numpy()).astype(int)
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    assert ((g > 150) & (r < 80) & (b < 100)).sum() > 20  # the goal cube
    assert ((r > 180) & (g < 80) & (b < 80)).sum() > 20  # the obstacle sphere
    fig, ax = plt.subplots()
    env.draw(ax, formula, states, title="panda")
    assert len(ax.images) == 1 and len(ax.lines) == 2 * 2  # a path and its start dot each
    out = tmp_path / "panda.png"
    fig.savefig(out)
    plt.close(fig)
    png = plt.imread(out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png[..., :3].std() > 0.1


def test_import_envs_works_without_the_panda_extra() -> None:
    code = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("pybullet", "pybullet_data", "pytorch_kinematics"):
            raise ImportError(f"blocked {name}")
sys.meta_path.insert(0, Block())
import torch, envs
env = envs.make("panda")
try:
    env.positions(torch.zeros(1, 65, 7))
except ImportError as exc:
    print("ImportError:", exc)
"""
    out = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert 'pip install -e ".[panda]"' in out.stdout


def test_panda_data_defaults_to_its_own_solver_settings_and_overrides_win() -> None:
    from ablate.data.generate import DataConfig, data_config, env_defaults

    cfg = data_config(["env=panda", "n_specs=8"])
    assert (cfg.solver.starts, cfg.solver.inits, cfg.solver.stop_rho, cfg.n_specs) == (4, 4, 0.1, 8)
    assert data_config(["env=panda", "solver.starts=8"]).solver.starts == 8
    assert data_config(["n_specs=8"]).solver == SolverConfig()  # linear: the generic settings
    assert env_defaults(DataConfig(env="panda")).solver.inits == 4
