"""AntMaze low-level controller: simulator wrapper, waypoint following, MPPI, shipped policy,
and the tool that trained it (tools/train_ant_policy.py) on tiny inputs."""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import itertools
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics", reason='needs the maze extra: pip install -e ".[maze]"')
pytest.importorskip("mujoco")

from envs.ant_control import follow_waypoints, make_ant_sim, make_controller
from envs.ant_control.mppi import MPPIConfig, MPPIController
from envs.ant_control.policy import WEIGHTS, features
from envs.maze import MazeGrid

TOOL = Path(__file__).resolve().parents[1] / "tools" / "train_ant_policy.py"


@functools.cache
def tool():
    """tools/train_ant_policy.py as a module (a script, not in any package)."""
    spec = importlib.util.spec_from_file_location("train_ant_policy", TOOL)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def sim():
    s = make_ant_sim()
    yield s
    s.close()


def cell(sim, row, col):
    return sim.maze.cell_rowcol_to_xy(np.array([row, col]))


class CountingZero:
    """Controller that outputs zeros and counts calls."""

    def __init__(self):
        self.calls = 0

    def reset(self):
        self.calls = 0

    def act(self, sim, goal_xy):
        self.calls += 1
        return np.zeros(8)


def test_world_frame_is_maze_frame(sim):
    assert sim.maze.maze_size_scaling == 4
    np.testing.assert_allclose(cell(sim, 1, 1), [-18.0, 12.0])
    assert len(sim.maze.maze_map) == 9 and len(sim.maze.maze_map[0]) == 12


def test_reset_places_ant_upright_at_rest(sim):
    xy = cell(sim, 7, 10) + np.array([0.3, -0.2])
    obs = sim.reset_to(xy)
    assert obs.shape == (27,)
    np.testing.assert_allclose(sim.xy(), xy)
    assert obs[0] == pytest.approx(0.75)  # torso height
    np.testing.assert_allclose(obs[1:5], [1, 0, 0, 0])  # upright quaternion
    np.testing.assert_allclose(obs[13:], 0.0)  # at rest
    assert not sim.flipped()
    np.testing.assert_allclose(sim.reset_to(xy, yaw=np.pi / 2)[1:5],
                               [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], atol=1e-12)


def test_follow_waypoints_runs_exactly_steps(sim):
    sim.reset_to(cell(sim, 1, 1))
    ctrl = CountingZero()
    wps = np.array([cell(sim, 1, 2), cell(sim, 1, 3)])
    out = follow_waypoints(sim, ctrl, wps, steps=7)
    assert ctrl.calls == 7
    assert out["xy"].shape == (8, 2) and out["obs"].shape == (8, 27) and out["actions"].shape == (7, 8)
    np.testing.assert_allclose(out["xy"][0], cell(sim, 1, 1))
    np.testing.assert_allclose(out["xy"][-1], sim.xy())
    assert out["reached"] is False and out["flipped"] is False


def test_step_matches_gymnasium_env_step(sim):
    """AntSim.step advances the physics exactly as the wrapped env's own step."""
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (5, 8))
    sim.reset_to(cell(sim, 3, 3))
    ours = [sim.step(a) for a in actions]
    sim.reset_to(cell(sim, 3, 3))
    ant = sim.env.unwrapped.ant_env
    theirs = [ant.step(a)[0][2:] for a in actions]
    np.testing.assert_allclose(ours, theirs, atol=1e-9)


def test_mppi_reaches_nearby_goal_in_corridor(sim):
    start, goal = cell(sim, 1, 1), cell(sim, 1, 1) + np.array([2.0, 0.0])
    sim.reset_to(start)
    ctrl = MPPIController(MPPIConfig(samples=12), seed=1)
    out = follow_waypoints(sim, ctrl, goal[None], steps=80)
    assert out["reached"], np.linalg.norm(out["xy"][-1] - goal)
    assert not out["flipped"]
    assert np.all(np.abs(out["actions"]) <= 1.0)


def test_shipped_policy_loads_and_acts_in_range(sim):
    assert WEIGHTS.exists() and WEIGHTS.stat().st_size < 1_000_000
    policy = make_controller("policy")
    sim.reset_to(cell(sim, 5, 6))
    out = follow_waypoints(sim, policy, cell(sim, 5, 7)[None], steps=30)
    assert out["actions"].shape == (30, 8)
    assert np.all(np.abs(out["actions"]) <= 1.0)
    assert np.abs(out["actions"]).max() > 0.05  # it does move the legs


def test_features_are_invariant_to_heading(sim):
    """Same ant pose and goal turned by 90 degrees about z -> same policy input."""
    xy = cell(sim, 5, 6)
    obs0 = sim.reset_to(xy, yaw=0.0)
    f0 = features(obs0, xy, xy + np.array([2.0, 0.5]))
    obs1 = sim.reset_to(xy, yaw=np.pi / 2)
    f1 = features(obs1, xy, xy + np.array([-0.5, 2.0]))
    np.testing.assert_allclose(f0, f1, atol=1e-9)
    assert f0.shape == (30,) and f0[-1] == pytest.approx(np.hypot(2.0, 0.5))


@pytest.mark.parametrize("kind", ["MIRROR", "TURN"])
def test_symmetry_maps_trajectories_to_trajectories(kind):
    """The augmentation's leg relabellings are exact symmetries of the simulated ant."""
    import mujoco

    tp = tool()
    sym = getattr(tp, kind)
    s = make_ant_sim(tp.OPEN_MAP)
    try:
        rng = np.random.default_rng(3)
        s.reset_to(np.zeros(2), yaw=0.7)
        for _ in range(10):
            s.step(rng.uniform(-1, 1, 8))
        s.data.qpos[:2] = 0.0
        mujoco.mj_forward(s.model, s.data)
        obs0, actions = s.obs(), rng.uniform(-1, 1, (10, 8))
        for a in actions:
            obs = s.step(a)
        o0, _, _ = tp.transform(obs0, np.zeros(2), np.zeros(8), sym)
        s.reset_to(np.zeros(2))
        s.data.qpos[2:], s.data.qvel[:] = o0[:13], o0[13:]
        mujoco.mj_forward(s.model, s.data)
        for a in actions:
            mirrored = s.step(tp.transform(obs0, np.zeros(2), a, sym)[2])
        expected = tp.transform(obs, np.zeros(2), np.zeros(8), sym)[0]
        np.testing.assert_allclose(mirrored, expected, atol=1e-8)
    finally:
        s.close()


def test_augment_gives_eight_consistent_copies():
    augment = tool().augment
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(4, 27))
    obs[:, 1:5] /= np.linalg.norm(obs[:, 1:5], axis=1, keepdims=True)
    x = features(obs, rng.normal(size=(4, 2)), rng.normal(size=(4, 2)))
    y = rng.uniform(-1, 1, (4, 8))
    xa, ya = augment(x, y)
    assert xa.shape == (32, 30) and ya.shape == (32, 8)
    np.testing.assert_allclose(xa[:4], x, atol=1e-12)  # the identity copy comes first
    np.testing.assert_allclose(np.linalg.norm(xa[:, 27:29], axis=1), np.tile(x[:, 29], 8), atol=1e-12)


def test_astar_on_large_maze(sim):
    """The simulator's own map through the project's grid (envs.maze), as bench and training use it."""
    maze_map = sim.maze.maze_map
    grid = MazeGrid(layout=tuple(map(tuple, maze_map)))
    path = grid.astar((1, 1), (7, 10))
    assert path[0] == (1, 1) and path[-1] == (7, 10)
    assert all(maze_map[r][c] == 0 for r, c in path)
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in itertools.pairwise(path))
    assert (1, 1) in grid.free_cells and (0, 0) not in grid.free_cells
    assert MazeGrid(layout=((0, 1, 0),)).astar((0, 0), (0, 2)) is None


def test_temp_files_are_removed():
    before = set(os.listdir(tempfile.gettempdir()))
    s = make_ant_sim(maze_map=[[1, 1, 1, 1], [1, 0, 0, 1], [1, 1, 1, 1]])
    path = s.env.unwrapped.tmp_xml_file_path
    s.close()
    assert not os.path.exists(path)
    leftovers = {n for n in set(os.listdir(tempfile.gettempdir())) - before if "ant" in n or n.endswith(".xml")}
    assert not leftovers


def test_lookahead_lifts_only_intermediate_waypoints():
    from envs.ant_control import _target

    xy, wp = np.array([1.0, 1.0]), np.array([1.5, 1.0])
    np.testing.assert_allclose(_target(xy, wp, True, 2.0), [3.0, 1.0])  # shown 2 m away
    np.testing.assert_allclose(_target(xy, wp, False, 2.0), wp)  # the last one as it is
    np.testing.assert_allclose(_target(xy, np.array([4.0, 1.0]), True, 2.0), [4.0, 1.0])  # far
    assert make_controller("policy").lookahead > 0 and getattr(make_controller("mppi"), "lookahead", 0) == 0


def test_unknown_controller_name():
    with pytest.raises(ValueError, match="policy"):
        make_controller("sac")


def tilt(sim, angle):
    """Roll the ant's torso by ``angle`` (rad) about its x axis, at rest, in place."""
    sim.data.qpos[3:7] = [np.cos(angle / 2), np.sin(angle / 2), 0.0, 0.0]
    sim.data.qvel[:] = 0.0
    sim._mj.mj_forward(sim.model, sim.data)


def test_mppi_guard_acts_only_while_tilted(sim):
    """guard_up 0.9: MPPI answers at 40 degrees of tilt (up z 0.77), the network when upright;
    without a guard the network always answers."""
    from envs.ant_control.policy import MLPPolicy

    guarded, plain = MLPPolicy.load(guard_up=0.9), MLPPolicy.load(guard_up=-1)
    assert plain.guard_up is None
    goal = cell(sim, 5, 7)
    sim.reset_to(cell(sim, 5, 6))
    np.testing.assert_array_equal(guarded.act(sim, goal), plain.act(sim, goal))
    assert guarded.guard_steps == 0 and guarded.steps == 1
    tilt(sim, np.deg2rad(40))
    assert sim.up_z() < 0.9
    expected = MPPIController().act(sim, goal)  # same default seed as the guard's
    np.testing.assert_allclose(guarded.act(sim, goal), expected)
    assert guarded.guard_steps == 1 and plain.act(sim, goal) is not None and plain.guard is None
    assert guarded.guarding and guarded.guard.nominal.any()  # MPPI keeps its plan while it acts
    sim.reset_to(cell(sim, 5, 6))  # upright again: the network answers, the guard's plan is dropped
    np.testing.assert_array_equal(guarded.act(sim, goal), plain.act(sim, goal))
    assert not guarded.guarding and not guarded.guard.nominal.any()


def test_guard_threshold_is_stored_with_the_weights(tmp_path):
    from envs.ant_control.policy import MLPPolicy

    weights = tool().weights
    with np.load(WEIGHTS, allow_pickle=False) as f:
        params = {k: f[k] for k in f.files}
    path = tmp_path / "guarded.npz"
    np.savez(path, **weights(params, 0.0, 1.3, 2.5, guard_up=0.85))
    policy = MLPPolicy.load(path)
    assert (policy.gain, policy.lookahead, policy.guard_up) == (1.3, 2.5, 0.85)
    assert MLPPolicy.load(path, guard_up=-1).guard_up is None


# The training tool (tools/train_ant_policy.py) on tiny inputs: each mode's function, seconds each.


def shipped_digest() -> str:
    return hashlib.sha256(WEIGHTS.read_bytes()).hexdigest()


def tiny_labels(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Features (n, 30) of random ant states and goals, labels (n, 8) in [-1, 1]."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(n, 27))
    obs[:, 1:5] /= np.linalg.norm(obs[:, 1:5], axis=1, keepdims=True)
    return features(obs, rng.normal(size=(n, 2)), rng.normal(size=(n, 2))), rng.uniform(-1, 1, (n, 8))


def test_the_tool_is_imported_by_nothing():
    """The script lives outside the packages (its atomic writes use ablate.data, which envs
    may not import), and no package module imports it."""
    import ast

    repo = TOOL.parents[1]
    assert TOOL.exists() and not (repo / "envs" / "ant_control" / "train_policy.py").exists()
    for part in ("ablate", "encoders", "backbones", "envs", "reports"):
        for path in (repo / part).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                         else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
                assert not any("train_policy" in n or "train_ant_policy" in n for n in names), path


def test_save_npz_is_atomic_and_plain(tmp_path, monkeypatch):
    tp = tool()
    path = tmp_path / "sub" / "w.npz"
    arrays = {"a": np.arange(3.0), "gain": np.array(1.4), "w": np.ones((2, 2), np.float32)}
    assert tp.save_npz(path, arrays) == path
    assert os.listdir(path.parent) == ["w.npz"]  # no temporary file left, no ".npz" appended
    back = tp.load_npz(path)
    assert set(back) == set(arrays)
    for k, v in arrays.items():
        assert back[k].dtype == v.dtype and np.array_equal(back[k], v)
    tp.save_npz(path, {"a": np.zeros(1)})  # replaces the file
    assert set(tp.load_npz(path)) == {"a"}
    with pytest.raises(TypeError, match="pickled"):
        tp.save_npz(path, {"o": np.array([{"x": 1}], dtype=object)})

    def broken(f, **arrays):
        f.write(b"half a file")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken)
    with pytest.raises(OSError, match="disk full"):
        tp.save_npz(path, {"a": np.ones(1)})
    monkeypatch.undo()
    assert os.listdir(path.parent) == ["w.npz"] and set(tp.load_npz(path)) == {"a"}  # the old file


def test_labels_build_and_round_trip(tmp_path):
    tp = tool()
    labels = tp.Labels()
    parts = [tiny_labels(3, seed=1), tiny_labels(2, seed=2)]
    for x, y in parts:
        labels.add(x, y)
    assert len(labels) == 5
    x, y = labels.arrays()
    np.testing.assert_array_equal(x, np.concatenate([p[0] for p in parts]))
    np.testing.assert_array_equal(y, np.concatenate([p[1] for p in parts]))
    back = tp.Labels.load(labels.save(tmp_path / "dataset.npz"))
    assert len(back) == 5
    for a, b in zip(back.arrays(), (x, y)):
        np.testing.assert_array_equal(a, b)


def test_fit_on_a_tiny_set():
    """Eight symmetric copies of a few labels, a short fit, a warm start that keeps its weights."""
    from envs.ant_control.policy import MLPPolicy

    tp = tool()
    x, y = tiny_labels(6)
    assert all(a is b for a, b in zip(tp.training_set(x, y, False), (x, y)))
    xa, ya = tp.training_set(x, y, True)
    assert xa.shape == (48, 30) and ya.shape == (48, 8)
    params, loss = tp.fit(xa, ya, tp.normalisation(xa), seed=0, grad_steps=20, hidden=8)
    assert {k: params[k].shape for k in tp.PARAMS} == {
        "mean": (30,), "std": (30,), "w0": (30, 8), "b0": (8,), "w1": (8, 8), "b1": (8,), "w2": (8, 8), "b2": (8,)}
    assert np.isfinite(loss) and np.all(params["std"] > 0)
    again, _ = tp.fit(xa, ya, tp.normalisation(xa), seed=0, grad_steps=20, hidden=8)
    assert all(np.array_equal(params[k], again[k]) for k in tp.PARAMS)  # seeded
    kept, _ = tp.fit(xa, ya, params, seed=1, grad_steps=3, hidden=8, lr=0.0)
    assert all(np.array_equal(params[k], kept[k]) for k in tp.PARAMS)  # warm start, nothing learnt
    actions = MLPPolicy(params).forward(x)
    assert actions.shape == (6, 8) and np.all(np.abs(actions) <= 1.0)


def test_command_line_defaults_are_the_settings_defaults():
    tp = tool()
    args = tp.parser().parse_args(["collect"])
    assert tp.settings(tp.Fitting, args) == tp.Fitting() and tp.settings(tp.Dagger, args) == tp.Dagger()
    args = tp.parser().parse_args(["refit", "d.npz", "--gains", "1", "1.2", "--no-augment", "--hidden", "8"])
    assert tp.settings(tp.Fitting, args) == tp.Fitting(gains=(1.0, 1.2), augment=False, hidden=8)
    assert args.out == WEIGHTS and args.dataset == Path("d.npz")
    with pytest.raises(SystemExit):
        tp.parser().parse_args([])  # a mode is required


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """``collect``: one DAgger round (MPPI alone) of a few labels and the final fit, 1 eval task."""
    tp = tool()
    root = tmp_path_factory.mktemp("ant_policy")
    before = shipped_digest()
    fitting = tp.Fitting(hidden=8, grad_steps=3, final_grad_steps=3, eval_tasks=1)
    success = tp.collect(root / "policy.npz", root, fitting, tp.Dagger(rounds=1, round0_steps=6, episode_steps=6))
    assert shipped_digest() == before
    return root, fitting, success


def test_collect_writes_a_policy_and_its_labels(tiny_run):
    from envs.ant_control.policy import MLPPolicy

    tp = tool()
    root, _, success = tiny_run
    assert sorted(p.name for p in root.iterdir()) == ["dataset.npz", "policy.npz"]
    data = tp.load_npz(root / "dataset.npz")
    assert set(data) == {"x", "y"} and len(data["x"]) >= 6 and data["x"].shape[1:] == (30,)
    assert data["y"].shape == (len(data["x"]), 8) and np.all(np.abs(data["y"]) <= 1.0)
    saved = tp.load_npz(root / "policy.npz")
    assert set(saved) == {*tp.PARAMS, "lift", "gain"} and saved["w0"].shape == (30, 8)
    assert 0.0 <= success <= 1.0 and MLPPolicy.load(root / "policy.npz").gain == 1.0


def test_collect_resumes_from_saved_labels(tiny_run):
    """A DAgger round 1 (beta 0.5: the policy acts too) on top of the saved labels."""
    tp = tool()
    root, fitting, _ = tiny_run
    first = tp.Labels.load(root / "dataset.npz")
    tp.collect(root / "policy_r1.npz", root, fitting, tp.Dagger(rounds=1, round_steps=6, episode_steps=6),
               "dataset_r1.npz", resume=root / "dataset.npz", start_round=1, init_policy=root / "policy.npz")
    x, y = tp.Labels.load(root / "dataset_r1.npz").arrays()
    assert len(x) >= len(first) + 6
    np.testing.assert_array_equal(x[: len(first)], first.arrays()[0])
    assert (root / "policy_r1.npz").exists()


def test_refit_and_retune_through_the_command_line(tiny_run, tmp_path):
    import torch

    tp = tool()
    root, _, _ = tiny_run
    before, threads = shipped_digest(), torch.get_num_threads()
    try:
        tp.main(["refit", str(root / "dataset.npz"), "--out", str(tmp_path / "refit.npz"), "--hidden", "8",
                 "--final-grad-steps", "3", "--eval-tasks", "1"])
        tp.main(["retune", str(WEIGHTS), "--out", str(tmp_path / "retuned.npz"), "--gains", "1.0", "1.4",
                 "--policy-lookahead", "2.5", "--guard-up", "0.9", "--eval-tasks", "1"])
    finally:
        torch.set_num_threads(threads)
    assert tp.load_npz(tmp_path / "refit.npz")["w1"].shape == (8, 8)
    retuned, shipped = tp.load_npz(tmp_path / "retuned.npz"), tp.load_npz(WEIGHTS)
    assert all(np.array_equal(retuned[k], shipped[k]) for k in tp.PARAMS)  # the same network
    assert float(retuned["gain"]) in (1.0, 1.4)
    assert (float(retuned["lookahead"]), float(retuned["guard_up"])) == (2.5, 0.9)
    assert shipped_digest() == before
