"""The maze grid (layout, cell <-> xy against gymnasium-robotics, A*, key/door tours), the maze
specification templates, window calibration, drawing, and ``import envs`` without the extra."""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import envs
from ablate.stl import (
    Always,
    And,
    Atom,
    Box,
    Eventually,
    Not,
    Or,
    Until,
    parse,
    robustness,
)
from ablate.stl.templates import TEMPLATES
from envs.maze import LARGE_MAZE, MazeGrid, corner_waypoints
from envs.maze_specs import (
    MazeTask,
    calibrate,
    goal_atom,
    hit_times,
    key_door_atoms,
    plan_tour,
)

GRID = MazeGrid()
ROOT = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------- layout


@pytest.mark.parametrize("scaling", [1.0, 4.0])
def test_layout_and_conversion_match_gymnasium_robotics(scaling) -> None:
    from gymnasium_robotics.envs.maze.maps import LARGE_MAZE as GYM_LARGE
    from gymnasium_robotics.envs.maze.maze_v4 import Maze

    assert [list(r) for r in LARGE_MAZE] == GYM_LARGE
    gym_maze = Maze(GYM_LARGE, scaling, 0.5)  # the class that converts; no XML is written
    grid = MazeGrid(scaling=scaling)
    assert len(grid.free_cells) == sum(v == 0 for row in GYM_LARGE for v in row) == 46
    for i, j in itertools.product(range(grid.rows), range(grid.cols)):
        np.testing.assert_allclose(grid.cell_to_xy((i, j)), gym_maze.cell_rowcol_to_xy(np.array([i, j])))
    rng = np.random.default_rng(0)
    hx, hy = grid.half_extent
    for xy in rng.uniform([-hx, -hy], [hx, hy], size=(500, 2)):
        assert grid.xy_to_cell(xy) == tuple(gym_maze.cell_xy_to_rowcol(xy))


def test_the_simulators_use_this_layout_and_scaling() -> None:
    from envs.pointmaze import point_sim

    gym_env = point_sim()  # PointEnv; the maze lives on the wrapping PointMazeEnv
    from envs.pointmaze import _SIM

    maze = _SIM["env"].unwrapped.maze
    assert maze.maze_size_scaling == envs.ENVS["pointmaze"].sim_scaling == 1
    assert maze.maze_map == [list(r) for r in LARGE_MAZE]
    assert gym_env.model.opt.timestep == envs.make("pointmaze").dt


def test_cells_are_unit_boxes_in_cell_units() -> None:
    atom = goal_atom(GRID, (1, 1))
    assert atom == Box(-4.5, 3.0, 1.0) and str(atom) == "box(-4.5, 3, 1)"
    inside = torch.tensor([[[-4.5 + 0.49, 3.0 - 0.49]]])
    outside = torch.tensor([[[-4.5 + 0.51, 3.0]]])
    assert robustness(atom, inside).item() == pytest.approx(0.01, abs=1e-5)
    assert robustness(atom, outside).item() < 0
    assert GRID.xy_to_cell(inside[0, 0].numpy()) == (1, 1)
    assert GRID.xy_to_cell(outside[0, 0].numpy()) == (1, 2)


# ----------------------------------------------------------------------------- search


def test_astar_finds_shortest_paths() -> None:
    for start in GRID.free_cells:
        dist = GRID.bfs_distances(start)
        assert set(dist) == set(GRID.free_cells)  # the maze is connected
        for goal in GRID.free_cells:
            path = GRID.astar(start, goal)
            assert path[0] == start and path[-1] == goal and len(path) - 1 == dist[goal]
            assert all(GRID.is_free(c) for c in path)
            assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in itertools.pairwise(path))
    assert GRID.astar((1, 1), (0, 0)) is None  # a wall
    dead_end = (7, 1)  # its only neighbour is (7, 2)
    assert list(GRID.neighbours(dead_end)) == [(7, 2)]
    assert GRID.astar((1, 1), dead_end, blocked=frozenset({(7, 2)})) is None


def _key_door_optimum(start, key, door, goal=None) -> int:
    """Brute force: BFS over (cell, key visited) states, door closed until the key."""
    frontier, seen, steps = [(start, start == key)], {(start, start == key)}, 0
    while frontier:
        nxt = []
        for cell, has_key in frontier:
            if has_key and cell == door:
                return steps
            for n in GRID.neighbours(cell):
                state = (n, has_key or n == key)
                if (n != door or has_key) and state not in seen:
                    seen.add(state)
                    nxt.append(state)
        frontier, steps = nxt, steps + 1
    return -1


def test_tours_respect_key_before_door() -> None:
    checked = 0
    for start, key, door in itertools.permutations(GRID.free_cells[::3], 3):
        found = GRID.tour(start, [key, door], before=[(0, 1)])
        optimum = _key_door_optimum(start, key, door)
        if optimum < 0:
            assert found is None
            continue
        order, path = found
        assert order == [0, 1] and path[0] == start and path[-1] == door
        assert len(path) - 1 == optimum  # shortest among the paths that respect the pair
        assert door not in path[: path.index(key)]  # the door is not passed before the key
        checked += 1
    assert checked > 1000
    # the door on the only way to a dead-end key: no tour at all
    assert GRID.tour((1, 1), [(7, 1), (7, 2)], before=[(0, 1)]) is None
    # without the pair the shortest visit goes through (7, 2) first
    assert GRID.tour((1, 1), [(7, 1), (7, 2)])[0] == [1, 0]


def test_tours_take_the_shortest_order() -> None:
    rng = np.random.default_rng(0)
    for _ in range(30):
        cells = [GRID.free_cells[i] for i in rng.choice(46, 4, replace=False)]
        start, goals = cells[0], cells[1:]
        order, path = GRID.tour(start, goals)
        best = min(sum(GRID.bfs_distances(a)[b] for a, b in itertools.pairwise((start, *p)))
                   for p in itertools.permutations(goals))
        assert len(path) - 1 == best and sorted(order) == [0, 1, 2]
        at = 0
        for g in order:  # the path visits the goals in this order (ValueError otherwise)
            at = path.index(goals[g], at)
        assert at == len(path) - 1
        order, path = GRID.tour(start, goals, ordered=True)
        assert order == [0, 1, 2]


def test_corner_waypoints_keep_turns_goals_and_the_end() -> None:
    path = [(1, 1), (1, 2), (1, 3), (1, 4), (2, 4), (3, 4), (3, 5)]
    assert corner_waypoints(path) == [(1, 4), (3, 4), (3, 5)]
    assert corner_waypoints(path, keep=[(1, 2)]) == [(1, 2), (1, 4), (3, 4), (3, 5)]


# ----------------------------------------------------------------------------- specifications


@pytest.mark.parametrize("template", TEMPLATES)
def test_maze_templates(template) -> None:
    env = envs.make("pointmaze")
    for seed in range(25):
        task = env.sample_task(template, np.random.default_rng([3, seed]))
        assert isinstance(task, MazeTask) and task.template == template
        atoms = [n for n in task.formula.walk() if isinstance(n, Atom)]
        assert all(isinstance(a, Box) and a.side == 1.0 for a in atoms)
        assert {(a.x, a.y) for a in atoms} == {tuple(GRID.cell_to_xy(c)) for c in task.cells}
        assert all(GRID.is_free(c) for c in task.cells) and len(set(task.cells)) == len(task.cells)
        assert not any(isinstance(n, Always) for n in task.formula.walk())  # no obstacle clauses
        assert parse(str(task.formula)) == task.formula
        start = GRID.xy_to_cell(task.x0[:2])
        assert GRID.is_free(start) and start not in task.cells and task.x0.shape == (4,)
        order, path = plan_tour(task, GRID, start)
        assert sorted(order) == sorted(task.visit) and len(path) - 1 <= env.maze.max_tour
        if template == "single":
            assert isinstance(task.formula, Eventually) and len(task.cells) == 1
        if template == "sequential":
            assert order == list(range(len(task.cells)))
        if template == "partial":
            keys, doors = key_door_atoms(task.formula)
            assert keys and doors and task.before
            for key, door in task.before:
                assert order.index(key) < order.index(door)
                assert goal_atom(GRID, task.cells[door]) in doors
                assert goal_atom(GRID, task.cells[key]) in keys
                i = path.index(task.cells[key])
                assert task.cells[door] not in path[:i]
        if template == "multi":
            assert isinstance(task.formula, (And, Or))


def test_hit_times_take_the_first_deep_enough_step_in_order() -> None:
    a, b = Box(0.0, 0.0, 1.0), Box(2.0, 0.0, 1.0)
    xy = np.zeros((11, 2))
    xy[:, 0] = np.linspace(-1, 3, 11)  # x = -1, -0.6, ..., 3: in a at steps 2, 3 and in b at 7, 8
    assert hit_times(xy, [a, b], margin=0.2) == [2, 7]
    assert hit_times(xy, [b, a], margin=0.2) is None  # a is not visited after b
    assert hit_times(xy, [a], margin=0.45) is None


def _visit_trajectory(points, steps_each=40):
    """A piecewise-linear xy trajectory through the points, ``steps_each`` steps a leg."""
    legs = [np.linspace(p, q, steps_each, endpoint=False) for p, q in zip(points, points[1:])]
    return np.concatenate([*legs, np.asarray(points[-1])[None]])


def test_calibrated_windows_cover_the_hits_and_verify() -> None:
    cells = [(1, 1), (1, 4), (3, 4)]
    a, b, c = (goal_atom(GRID, x) for x in cells)
    T = 64 * 2
    xy = _visit_trajectory([GRID.cell_to_xy(x) for x in cells])  # (81, 2): hits near 0, 40, 80
    xy = np.concatenate([xy, np.repeat(xy[-1:], T + 1 - len(xy), 0)])
    hits = dict(zip((a, b, c), hit_times(xy, [a, b, c], 0.2)))
    rng = np.random.default_rng(0)
    skeletons = [
        Eventually(0, T - 1, And((a, Eventually(0, T - 1, And((b, Eventually(0, T - 1, c))))))),
        And((Until(0, T - 1, Not(c), b), Eventually(0, T - 1, c), Eventually(0, T - 1, a))),
        Or((Eventually(0, T - 1, b), Eventually(0, T - 1, goal_atom(GRID, (7, 10))))),
    ]
    pos = torch.as_tensor(xy)[None]
    for skeleton in skeletons:
        for _ in range(20):
            formula = calibrate(skeleton, [hits], T, slack=16, rng=rng)
            assert type(formula) is type(skeleton) and robustness(formula, pos).item() > 0
            for node in formula.walk():
                if isinstance(node, (Eventually, Until)):
                    assert 0 <= node.a <= node.b <= T - 1
    seq = calibrate(skeletons[0], [hits], T, slack=0, rng=rng)  # no slack: the hit times themselves
    inner = seq.child.args[1]
    assert (seq.a, seq.b) == (hits[a],) * 2 and inner.a == inner.b == hits[b] - hits[a]
    partial = calibrate(skeletons[1], [hits], T, slack=0, rng=rng)
    assert partial.args[0].b == hits[b] and (partial.args[1].a, partial.args[1].b) == (hits[c],) * 2
    # two demonstrations: the windows cover both
    later = {k: v + 10 for k, v in hits.items()}
    both = calibrate(skeletons[0], [hits, later], T, slack=0, rng=rng)
    assert (both.a, both.b) == (hits[a], hits[a] + 10)


def test_draw_shows_walls_keys_doors_and_paths() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env = envs.make("pointmaze")
    formula = parse("!box(-4.5, 3, 1) U[0,100] box(-2.5, 3, 1) & F[0,511] box(-4.5, 3, 1)")
    fig, ax = plt.subplots()
    paths = torch.zeros(2, 513, 4)
    env.draw(ax, formula, paths, x0=np.zeros(4), title="t")
    walls = sum(v for row in LARGE_MAZE for v in row)
    assert len(ax.patches) == walls + 2
    colors = {tuple(p.get_facecolor()[:3]) for p in ax.patches[walls:]}
    assert len(colors) == 2  # key and door differ
    assert sorted(t.get_text() for t in ax.texts) == ["D", "K"] and len(ax.lines) == 2 * 2 + 1
    assert ax.get_xlim() == (-6.0, 6.0) and ax.get_ylim() == (-4.5, 4.5)
    plt.close(fig)


def test_envs_import_without_the_maze_extra() -> None:
    code = (
        "import sys\n"
        "for m in ('gymnasium', 'gymnasium_robotics', 'mujoco'): sys.modules[m] = None\n"
        "import numpy as np, envs\n"
        "assert {'pointmaze', 'antmaze'} <= set(envs.ENVS)\n"
        "env = envs.make('pointmaze')\n"
        "env.sample_task('partial', np.random.default_rng(0))\n"  # no simulator needed
        "try:\n"
        "    env.track_tour(np.zeros(4), np.zeros((1, 2)), np.ones(1, bool))\n"
        "except ImportError as e:\n"
        "    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120,
                         check=False)
    assert out.returncode == 0, out.stderr
    assert 'pip install -e ".[maze]"' in out.stdout
