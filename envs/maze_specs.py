"""Maze specifications, their demonstrations, and the env base of PointMaze and AntMaze.

Objects are maze cells: ``box(x, y, 1)`` atoms centred on a free cell, in the cell units of
:mod:`envs.maze` (cell side 1.0). There are no obstacle clauses (the walls are the obstacles).
The templates (REFERENCE.md) are drawn as skeletons with placeholder windows ``[0, T]``:

- ``single``: ``F[.] g``.
- ``multi``: an and/or tree (depth <= 2) of reaches, as for Linear.
- ``sequential``: ``F[.](g1 & F[.](g2 & ... F[.] gn))``.
- ``partial``: key/door pairs ``!door U[.] key`` (the door cell is not entered until the key
  cell has been visited), each door also reached (``F[.] door``); other goals get reaches.

A demonstration visits the goals a skeleton needs (one choice per ``|``) along the shortest
A* tour that respects every key/door pair, and a controller tracks the tour's waypoints in the
simulator. The windows are then calibrated from when the executed trajectories actually reach
each goal (:func:`calibrate`), and every demonstration is verified with exact robustness.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np
import torch
from torch import Tensor

from ablate.stl import (
    And,
    Atom,
    Box,
    Eventually,
    Formula,
    Not,
    Or,
    Until,
    batch_robustness,
)
from ablate.stl.templates import SceneConfig
from envs.base import Env, Solution, Task, draw_paths
from envs.maze import Cell, MazeGrid, corner_waypoints

CELL_GRID = MazeGrid()  # the large maze in cell units
MAZE_EXTRA = 'the maze envs need the [maze] extra: pip install -e ".[maze]"'


class NoTorchDynamics(NotImplementedError, ValueError):
    """A simulated env was asked for a torch rollout (a ValueError too, so the CLI reports it
    as a one-line error: e.g. ``backbone=ctg`` guidance on a maze)."""


@dataclass(frozen=True)
class MazeScene:
    """How maze specifications are drawn and timed (cell units, steps)."""

    goal_counts: tuple[int, ...] = (2, 3, 4)  # multi, sequential, partial
    max_tour: int = 24  # most cells a demonstration may walk: what the controller covers in time
    slack: int = 64  # a reach window is [t - s1, t + s2] around its hit t, s1, s2 ~ U{0..slack}
    hit_margin: float = 0.2  # a goal is visited once the robot is this deep inside its cell
    start_noise: float = 0.25  # start xy uniform within +-this of a free cell's centre
    max_tries: int = 1000


@dataclass(frozen=True)
class MazeTask(Task):
    """A :class:`Task` with the plan its skeleton implies: goal cells (index = goal id), the
    goals a demonstration visits, key/door pairs (goal ids) and whether the order is fixed."""

    cells: tuple[Cell, ...] = field(default=(), compare=False)
    visit: tuple[int, ...] = field(default=(), compare=False)
    before: tuple[tuple[int, int], ...] = field(default=(), compare=False)
    ordered: bool = field(default=False, compare=False)


def goal_atom(grid: MazeGrid, cell: Cell) -> Box:
    """The cell as an atom: a box of the cell's side at its centre."""
    x, y = grid.cell_to_xy(cell)
    return Box(float(x), float(y), grid.scaling)


# ----------------------------------------------------------------------------- skeletons


Skeleton = tuple[Formula, list[int] | None, list[tuple[int, int]]]  # formula, visit, key/door


def _reach(goal: Formula, last: int) -> Formula:
    return Eventually(0, last, goal)


def _single(atoms: list[Box], last: int, rng: np.random.Generator) -> Skeleton:
    return _reach(atoms[0], last), None, []


def _multi(atoms: list[Box], last: int, rng: np.random.Generator) -> Skeleton:
    """Root And/Or over groups of goals, a group of >= 2 the opposite operator; the goals a
    demonstration visits are one group of a root Or, one goal of each group of a root And."""
    root_and = rng.random() < 0.5
    n = len(atoms)
    cuts = np.sort(rng.choice(np.arange(1, n), size=int(rng.integers(2, n + 1)) - 1, replace=False))
    groups = [list(map(int, g)) for g in np.split(rng.permutation(n), cuts)]
    operands = []
    for group in groups:
        reaches = [_reach(atoms[i], last) for i in group]
        inner = Or if root_and else And
        operands.append(reaches[0] if len(reaches) == 1 else inner(tuple(reaches)))
    if root_and:  # every group, one goal of each
        visit = [group[int(rng.integers(len(group)))] for group in groups]
        return And(tuple(operands)), visit, []
    return Or(tuple(operands)), groups[int(rng.integers(len(groups)))], []


def _sequential(atoms: list[Box], last: int, rng: np.random.Generator) -> Skeleton:
    node = _reach(atoms[-1], last)
    for atom in reversed(atoms[:-1]):
        node = Eventually(0, last, And((atom, node)))
    return node, None, []


def _partial(atoms: list[Box], last: int, rng: np.random.Generator) -> Skeleton:
    """Key/door pairs drawn from a random total order (key earlier), as Linear's orderings."""
    n = len(atoms)
    order = rng.permutation(n)
    pairs = [(int(order[i]), int(order[j])) for i in range(n) for j in range(i + 1, n)]  # (key, door)
    chosen = [pairs[k] for k in sorted(rng.choice(len(pairs), size=int(rng.integers(1, n)), replace=False))]
    clauses: list[Formula] = [Until(0, last, Not(atoms[door]), atoms[key]) for key, door in chosen]
    clauses += [_reach(atoms[d], last) for d in sorted({door for _, door in chosen})]
    in_pair = {i for pair in chosen for i in pair}
    clauses += [_reach(atoms[i], last) for i in range(n) if i not in in_pair]
    return And(tuple(clauses)), None, chosen


# template -> builder of (formula, goals visited (None: all), key/door pairs)
SKELETONS = {"single": _single, "multi": _multi, "sequential": _sequential, "partial": _partial}
ORDERED = {"sequential"}  # templates whose goals are visited in the given order


def sample_skeleton(template: str, grid: MazeGrid, scene: MazeScene, horizon: int,
                    rng: np.random.Generator) -> MazeTask:
    """Goal cells and a formula with placeholder windows [0, T] (x0 not yet set)."""
    if template not in SKELETONS:
        raise ValueError(f"unknown template {template!r}; choose one of {', '.join(SKELETONS)}")
    n = 1 if template == "single" else int(rng.choice(scene.goal_counts))
    cells = [grid.free_cells[i] for i in rng.choice(len(grid.free_cells), size=n, replace=False)]
    atoms = [goal_atom(grid, c) for c in cells]
    formula, visit, before = SKELETONS[template](atoms, horizon - 1, rng)
    visit = list(range(n)) if visit is None else visit
    return MazeTask(formula, template, np.zeros(0), tuple(cells), tuple(visit), tuple(before),
                    template in ORDERED)


def plan_tour(task: MazeTask, grid: MazeGrid, start: Cell) -> tuple[list[int], list[Cell]] | None:
    """Shortest tour of the task's visited goals from ``start``: (goal ids in visit order,
    path cells), key/door pairs respected; None if there is none."""
    goals = [task.cells[g] for g in task.visit]
    local = {g: k for k, g in enumerate(task.visit)}
    before = [(local[k], local[d]) for k, d in task.before if k in local and d in local]
    found = grid.tour(start, goals, before, task.ordered)
    if found is None:
        return None
    order, path = found
    return [task.visit[k] for k in order], path


def sample_start(task: MazeTask, grid: MazeGrid, scene: MazeScene,
                 rng: np.random.Generator) -> np.ndarray | None:
    """A start xy (2,) near the centre of a free non-goal cell (tried in random order) from
    which the tour is at most ``max_tour`` cells; None if there is no such cell."""
    candidates = [c for c in grid.free_cells if c not in task.cells]
    for k in rng.permutation(len(candidates)):
        tour = plan_tour(task, grid, candidates[k])
        if tour is not None and len(tour[1]) - 1 <= scene.max_tour:
            return grid.cell_to_xy(candidates[k]) + rng.uniform(-scene.start_noise, scene.start_noise, 2)
    return None


# ----------------------------------------------------------------------------- calibration


def hit_times(xy: np.ndarray, atoms: Sequence[Box], margin: float) -> list[int] | None:
    """When a trajectory visits the atoms in turn: xy (T+1, 2) -> for each atom the first step
    at least ``margin`` inside its box, no earlier than the previous atom's; None if some atom
    is never reached so."""
    out, start = [], 0
    for atom in atoms:
        depth = atom.side / 2 - np.abs(xy[start:] - np.asarray(atom.center)).max(-1)  # (L,)
        deep = np.nonzero(depth >= margin)[0]
        if len(deep) == 0:
            return None
        start += int(deep[0])
        out.append(start)
    return out


def _window(rel: list[int], last: int, slack: int, rng: np.random.Generator) -> tuple[int, int]:
    """[min - s1, max + s2] around relative hit times, clipped to [0, last]."""
    a = max(0, min(rel) - int(rng.integers(0, slack + 1)))
    b = min(last, max(rel) + int(rng.integers(0, slack + 1)))
    return a, max(a, b)


def _random_window(last: int, rng: np.random.Generator) -> tuple[int, int]:
    a = int(rng.integers(0, last))
    return a, int(rng.integers(a + 1, last + 1))


def calibrate(formula: Formula, hits: list[dict[Atom, int]], horizon: int, slack: int,
              rng: np.random.Generator) -> Formula:
    """The skeleton with every window set from the demonstrations' hit times (one dict
    atom -> step per demonstration): a reach ``F[.] g`` gets a window around when the demos
    reach g, relative to the enclosing reach's hit (sequential); ``!door U[.] key`` gets
    [0, key's hit + slack]; reaches of goals no demo visits (an untaken ``|``) keep a random
    window. Windows stay within [0, horizon - 1]."""
    last = horizon - 1

    def visit(node: Formula, ref: list[int]) -> Formula:
        if isinstance(node, Eventually):
            target = node.child if isinstance(node.child, Atom) else node.child.children[0]
            if not hits or target not in hits[0]:
                return Eventually(*_random_window(last, rng), node.child)
            at = [h[target] for h in hits]
            a, b = _window([t - r for t, r in zip(at, ref)], last, slack, rng)
            return Eventually(a, b, visit(node.child, at))
        if isinstance(node, Until) and hits and isinstance(node.right, Atom) and node.right in hits[0]:
            rel = [h[node.right] - r for h, r in zip(hits, ref)]
            return Until(0, min(last, max(rel) + int(rng.integers(0, slack + 1))), node.left, node.right)
        return node.with_children(tuple(visit(c, ref) for c in node.children))

    return visit(formula, [0] * len(hits))


# ----------------------------------------------------------------------------- the env base


@dataclass(frozen=True)
class MazeEnv(Env):
    """Shared by the maze envs: tasks on the grid, demonstrations by A* and a tracking
    controller in the simulator, drawing. Subclasses set ``sim_scaling`` and implement
    :meth:`track_tour` and :meth:`execute`."""

    simulated: ClassVar[bool] = True
    sim_scaling: ClassVar[float]  # gymnasium-robotics' maze_size_scaling: world = cell units x this
    # demonstrations follow every cell centre of the tour (True) or only its turns and goals
    every_cell: ClassVar[bool] = False
    horizon: int = 512
    scene: SceneConfig = SceneConfig(  # the maze's bounds; its sampler is not used
        lower=(-6.0, -4.5), upper=(6.0, 4.5), horizon=512, goal_shape="box", goal_size=(1.0, 1.0),
        obstacle_shape="box", obstacle_size=(1.0, 1.0), start_lower=(-6.0, -4.5), start_upper=(6.0, 4.5))
    maze: MazeScene = MazeScene()

    @property
    def grid(self) -> MazeGrid:
        """The layout in cell units (side 1.0): what specifications and states use."""
        return CELL_GRID

    def integrate(self, x0: Tensor, u: Tensor) -> Tensor:
        raise NoTorchDynamics(
            f"{self.name} is simulated in MuJoCo: there is no torch rollout of controls. Plans are "
            f"scored on their predicted states and run with env.execute(x0, states, controls)")

    # -- to be implemented by the simulators
    def track_tour(self, x0: np.ndarray, waypoints: np.ndarray,
                   goal: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """Follow waypoints (k, 2) in cell units (``goal`` (k,) marks goal cells) from x0 (n,)
        for ``horizon`` steps -> states (T+1, n), controls (T, m), and False if the run
        must not be kept (e.g. the ant flipped over)."""
        raise NotImplementedError

    # -- tasks
    def sample_task(self, template: str, rng: np.random.Generator) -> MazeTask:
        """A skeleton (placeholder windows) with a start from which its tour fits the horizon."""
        for _ in range(self.maze.max_tries):
            task = sample_skeleton(template, self.grid, self.maze, self.horizon, rng)
            start = sample_start(task, self.grid, self.maze, rng)
            if start is not None:
                return replace(task, x0=self.start_state(start, rng))
        raise RuntimeError(f"no {template} maze task with a tour of <= {self.maze.max_tour} cells "
                           f"in {self.maze.max_tries} tries")

    def demonstrate(self, tasks: list[MazeTask], rngs: list[np.random.Generator], config, solve=None):
        """``config.stop_starts`` (the dataset's demos per spec; else ``config.starts``) runs
        per task, the task's own start first, every run's windows calibrated jointly, each run
        scored by exact robustness of its executed xy -> (calibrated tasks, Solution). The
        gradient solver (``solve``) is not used: A* and the simulator make the paths."""
        count = config.stop_starts or config.starts
        done, parts = [], []
        for task, rng in zip(tasks, rngs):
            task, part = self._demonstrate_one(task, rng, count)
            done.append(task)
            parts.append(part)
        stack = [torch.as_tensor(np.stack([p[k] for p in parts])) for k in range(4)]
        return done, Solution(x0=stack[0], controls=stack[1], states=stack[2], robustness=stack[3])

    def _demonstrate_one(self, task: MazeTask, rng: np.random.Generator, count: int):
        starts = [task.x0]
        for _ in range(count - 1):
            xy = sample_start(task, self.grid, self.maze, rng)
            starts.append(task.x0 if xy is None else self.start_state(xy, rng))
        runs, hits = [], []
        for x0 in starts:
            order, path = plan_tour(task, self.grid, self.grid.xy_to_cell(x0[:2]))
            goals = [task.cells[g] for g in order]
            cells = path[1:] if self.every_cell else corner_waypoints(path, keep=goals)
            waypoints = np.array([self.grid.cell_to_xy(c) for c in cells])
            goal = np.array([c in task.cells for c in cells])
            states, controls, ok = self.track_tour(x0, waypoints, goal)
            runs.append((x0, controls, states, ok))
            atoms = [goal_atom(self.grid, task.cells[g]) for g in order]
            at = hit_times(states[:, :2], atoms, self.maze.hit_margin) if ok else None
            if at is not None:
                hits.append(dict(zip(atoms, at)))
        task = replace(task, formula=calibrate(task.formula, hits, self.horizon, self.maze.slack, rng))
        states = torch.as_tensor(np.stack([r[2] for r in runs]), dtype=torch.float64)
        rho = batch_robustness([task.formula], self.positions(states)[None])[0].numpy()
        rho = np.where([r[3] for r in runs], rho, -np.inf)
        return task, (np.stack([r[0] for r in runs]), np.stack([r[1] for r in runs]), states.numpy(), rho)

    # -- drawing
    def draw(self, ax, formula: Formula, trajectories=None, x0=None, title: str | None = None):
        """Walls (grey), goal cells (green; keys gold 'K', doors purple 'D'), paths with their
        starts (dots), ``x0`` (black). trajectories: (k, T + 1, n); x0: (n,)."""
        from matplotlib import patches

        grid = self.grid
        for i, j in ((i, j) for i in range(grid.rows) for j in range(grid.cols) if not grid.is_free((i, j))):
            x, y = grid.cell_to_xy((i, j))
            ax.add_patch(patches.Rectangle((x - 0.5, y - 0.5), 1.0, 1.0, color="0.55"))
        keys, doors = key_door_atoms(formula)
        for atom in dict.fromkeys(n for n in formula.walk() if isinstance(n, Atom)):
            color, mark = ("tab:green", "")
            if atom in keys or atom in doors:
                color, mark = ("gold", "K") if atom in keys else ("tab:purple", "D")
            half = atom.size / 2
            ax.add_patch(patches.Rectangle((atom.x - half, atom.y - half), atom.size, atom.size,
                                           color=color, alpha=0.45))
            if mark:
                ax.text(atom.x, atom.y, mark, ha="center", va="center", fontsize=7)
        hx, hy = grid.half_extent
        draw_paths(ax, trajectories, x0, (-hx, -hy), (hx, hy), title, lw=1.0)


def key_door_atoms(formula: Formula) -> tuple[set[Atom], set[Atom]]:
    """Atoms that are keys (right of an Until) and doors (negated left of an Until)."""
    keys, doors = set(), set()
    for node in formula.walk():
        if isinstance(node, Until):
            keys |= {n for n in node.right.walk() if isinstance(n, Atom)}
            doors |= {n for n in node.left.walk() if isinstance(n, Atom)}
    return keys, doors
