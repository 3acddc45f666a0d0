"""The large D4RL maze as a grid: layout, cell <-> xy conversion, A* and tours of goal cells.

Cells are ``(row, col)``, row 0 at the top, as in gymnasium-robotics' ``maze_map``. The xy frame
is gymnasium-robotics' divided by ``maze_size_scaling``: the maze is centred on the origin and a
cell has side 1.0 (REFERENCE.md). PointMaze (scaling 1) uses it unchanged; AntMaze (scaling 4)
divides the simulator's xy by 4, so specifications read the same in both mazes.

No simulator is needed here: the layout is gymnasium-robotics' ``LARGE_MAZE`` (tests check it
against the installed package).
"""

from __future__ import annotations

import functools
import heapq
import itertools
import math
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

Cell = tuple[int, int]

# gymnasium_robotics.envs.maze.maps.LARGE_MAZE: 1 wall, 0 free
LARGE_MAZE: tuple[tuple[int, ...], ...] = (
    (1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1),
    (1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1),
    (1, 0, 1, 1, 0, 1, 0, 1, 0, 1, 0, 1),
    (1, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1),
    (1, 0, 1, 1, 1, 1, 0, 1, 1, 1, 0, 1),
    (1, 0, 0, 1, 0, 1, 0, 0, 0, 0, 0, 1),
    (1, 1, 0, 1, 0, 1, 0, 1, 0, 1, 1, 1),
    (1, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1),
    (1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1),
)

_MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1))


@dataclass(frozen=True)
class MazeGrid:
    """A maze layout (rows of 0 free / 1 wall) with cells of side ``scaling``."""

    layout: tuple[tuple[int, ...], ...] = LARGE_MAZE
    scaling: float = 1.0
    free_cells: tuple[Cell, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        free = tuple((i, j) for i, row in enumerate(self.layout) for j, v in enumerate(row) if v == 0)
        object.__setattr__(self, "free_cells", free)

    @property
    def rows(self) -> int:
        return len(self.layout)

    @property
    def cols(self) -> int:
        return len(self.layout[0])

    @property
    def half_extent(self) -> tuple[float, float]:
        """Half width and half height of the maze: the xy bounds are +-(these)."""
        return self.cols / 2 * self.scaling, self.rows / 2 * self.scaling

    # -- conversion (gymnasium-robotics' Maze.cell_rowcol_to_xy / cell_xy_to_rowcol)
    def cell_to_xy(self, cell: Sequence[int]) -> np.ndarray:
        """Centre (2,) of cell (row, col)."""
        hx, hy = self.half_extent
        return np.array([(cell[1] + 0.5) * self.scaling - hx, hy - (cell[0] + 0.5) * self.scaling])

    def xy_to_cell(self, xy: Sequence[float]) -> Cell:
        """The cell (row, col) that contains point xy (2,)."""
        hx, hy = self.half_extent
        return math.floor((hy - xy[1]) / self.scaling), math.floor((xy[0] + hx) / self.scaling)

    def is_free(self, cell: Cell) -> bool:
        i, j = cell
        return 0 <= i < self.rows and 0 <= j < self.cols and self.layout[i][j] == 0

    def neighbours(self, cell: Cell, blocked: frozenset[Cell] = frozenset()) -> Iterable[Cell]:
        """The free, unblocked cells sharing a side with ``cell``."""
        for di, dj in _MOVES:
            nxt = (cell[0] + di, cell[1] + dj)
            if self.is_free(nxt) and nxt not in blocked:
                yield nxt

    # -- search
    def bfs_distances(self, start: Cell, blocked: frozenset[Cell] = frozenset()) -> dict[Cell, int]:
        """Steps from ``start`` to every reachable cell (breadth-first), ``blocked`` cells avoided."""
        dist = {start: 0}
        queue = deque([start])
        while queue:
            cell = queue.popleft()
            for nxt in self.neighbours(cell, blocked):
                if nxt not in dist:
                    dist[nxt] = dist[cell] + 1
                    queue.append(nxt)
        return dist

    def astar(self, start: Cell, goal: Cell, blocked: frozenset[Cell] = frozenset()) -> list[Cell] | None:
        """A shortest 4-connected path [start, ..., goal] avoiding ``blocked`` (Manhattan
        heuristic, ties broken by insertion order: deterministic); None if there is none."""
        if start in blocked or goal in blocked or not (self.is_free(start) and self.is_free(goal)):
            return None
        counter = itertools.count()
        frontier = [(_manhattan(start, goal), next(counter), start)]
        came_from: dict[Cell, Cell | None] = {start: None}
        cost = {start: 0}
        while frontier:
            _, _, cell = heapq.heappop(frontier)
            if cell == goal:
                return _unwind(came_from, goal)
            for nxt in self.neighbours(cell, blocked):
                new = cost[cell] + 1
                if new < cost.get(nxt, math.inf):
                    cost[nxt], came_from[nxt] = new, cell
                    heapq.heappush(frontier, (new + _manhattan(nxt, goal), next(counter), nxt))
        return None

    def distances(self, start: Cell, blocked: frozenset[Cell] = frozenset()) -> dict[Cell, int]:
        """:meth:`bfs_distances`, cached per process (do not modify the result)."""
        return _cached_distances(self, start, blocked)

    def tour(self, start: Cell, goals: Sequence[Cell], before: Sequence[tuple[int, int]] = (),
             ordered: bool = False) -> tuple[list[int], list[Cell]] | None:
        """The shortest visit of every goal from ``start``: (visit order as indices into
        ``goals``, path cells [start, ..., last goal]); None if no order works.

        ``before``: pairs (key, door) of goal indices; the door cell is neither entered nor
        passed through until the key has been visited (blocked in A* until then), and the key
        is visited first. ``ordered``: visit in the given order only (sequential specs).
        Orders are compared by BFS lengths; A* then builds the path of the best one."""
        best, best_length = None, math.inf
        orders = [tuple(range(len(goals)))] if ordered else itertools.permutations(range(len(goals)))
        for order in orders:
            position = {g: k for k, g in enumerate(order)}
            if any(position[key] > position[door] for key, door in before):
                continue
            length, here = 0, start
            for locked, g in self._legs(goals, order, before):
                length += self.distances(here, locked).get(goals[g], math.inf)
                here = goals[g]
            if length < best_length:
                best, best_length = order, length
        if best is None or best_length == math.inf:
            return None
        path, here = [start], start
        for locked, g in self._legs(goals, best, before):
            path += self.astar(here, goals[g], locked)[1:]
            here = goals[g]
        return list(best), path

    @staticmethod
    def _legs(goals: Sequence[Cell], order: Sequence[int], before: Sequence[tuple[int, int]]):
        """(cells locked on the leg, goal index) per leg of a visit order."""
        visited: set[int] = set()
        for g in order:
            yield frozenset(goals[door] for key, door in before if key not in visited), g
            visited.add(g)


@functools.lru_cache(maxsize=4096)
def _cached_distances(grid: MazeGrid, start: Cell, blocked: frozenset[Cell]) -> dict[Cell, int]:
    return grid.bfs_distances(start, blocked)


def _manhattan(a: Cell, b: Cell) -> int:
    return abs(a[0] - b[0]) + abs(a[1] - b[1])


def _unwind(came_from: dict[Cell, Cell | None], goal: Cell) -> list[Cell]:
    path = [goal]
    while (prev := came_from[path[-1]]) is not None:
        path.append(prev)
    return path[::-1]


def corner_waypoints(path: Sequence[Cell], keep: Iterable[Cell] = ()) -> list[Cell]:
    """The cells of a path where it turns, its last cell, and every cell in ``keep`` (goals),
    in path order: straight runs need no intermediate waypoint. The first cell is left out."""
    keep = set(keep)
    out = []
    for k in range(1, len(path)):
        last = k == len(path) - 1
        turns = not last and (path[k + 1][0] - path[k - 1][0]) * (path[k + 1][1] - path[k - 1][1]) != 0
        if last or turns or path[k] in keep:
            out.append(path[k])
    return out
