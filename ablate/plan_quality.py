"""How good a chosen plan is as a path, beside whether it satisfies (issue #44).

For one plan: the longest step between consecutive planned positions, the share of planned
positions inside walls (mazes) or inside the specification's obstacles (other envs), and the
gap between the planned and the executed positions (mean and max distance). Positions are what
the predicates read (``env.positions``): maze cells (side 1.0), workspace units elsewhere.

Obstacles: on the mazes, the wall cells of the env's layout (the specification's door regions
are not walls). Elsewhere, the specification's obstacle atoms: those that only ever appear
negated (:func:`ablate.stl.polarity.atom_polarity`); a position is inside one where its margin
is positive. A specification with no obstacle atom has no share (None), and neither has a plan
with a non-finite position (every measure None).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from ablate.stl import Formula
from ablate.stl.margins import atom_margins
from ablate.stl.polarity import atom_polarity
from envs.maze import MazeGrid
from envs.maze_specs import MazeEnv

COLUMNS = ("plan_longest_step", "plan_in_obstacles", "plan_gap_mean", "plan_gap_max")
"""The eval csv columns :func:`plan_quality` fills, in order."""


def longest_step(xy: np.ndarray) -> float:
    """The longest distance between consecutive positions of a path xy (L, d), L >= 2."""
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=-1).max())


def in_walls(grid: MazeGrid, xy: np.ndarray) -> np.ndarray:
    """Whether each position of xy (L, 2) lies in a wall cell of ``grid`` or outside the maze:
    (L,) bool (cells as :meth:`MazeGrid.xy_to_cell`; a non-finite position counts as a wall)."""
    hx, hy = grid.half_extent
    finite = np.isfinite(xy).all(axis=1)
    xy = np.where(finite[:, None], xy, 0.0)
    rows = np.floor((hy - xy[:, 1]) / grid.scaling).astype(np.int64)
    cols = np.floor((xy[:, 0] + hx) / grid.scaling).astype(np.int64)
    inside = finite & (rows >= 0) & (rows < grid.rows) & (cols >= 0) & (cols < grid.cols)
    layout = np.asarray(grid.layout)
    wall = np.ones(len(xy), dtype=bool)
    wall[inside] = layout[rows[inside], cols[inside]] == 1
    return wall


def wall_shares(grid: MazeGrid, xy: torch.Tensor) -> torch.Tensor:
    """For plans xy (K, L, 2): the share of each one's positions in walls or outside the maze,
    (K,) float (as :func:`in_walls`; a non-finite position counts as in a wall)."""
    flat = xy.detach().cpu().double().reshape(-1, 2).numpy()
    inside = in_walls(grid, flat).reshape(xy.shape[:-1])
    return torch.from_numpy(inside.mean(axis=-1))


def in_obstacles(formula: Formula, xy: np.ndarray) -> np.ndarray | None:
    """Whether each position of xy (L, d) lies inside one of the formula's obstacle atoms
    (margin > 0): (L,) bool; None if the formula has no obstacle atom."""
    obstacles = [atom for atom, negative_only in atom_polarity(formula).items() if negative_only]
    if not obstacles:
        return None
    axes = torch.as_tensor(xy, dtype=torch.float64).T[None, :, None, :]  # (1, d, 1, L)
    margins = atom_margins([formula], axes)[0]
    return np.any([margins[atom][0].numpy() > 0 for atom in obstacles], axis=0)


def gap(planned: np.ndarray, executed: np.ndarray) -> tuple[float, float]:
    """Mean and max distance between planned and executed positions, both (L, d)."""
    distance = np.linalg.norm(planned - executed, axis=-1)
    return float(distance.mean()), float(distance.max())


def plan_quality(env, formula: Formula, planned: torch.Tensor, executed: torch.Tensor) -> dict:
    """The measures of one plan, keyed by :data:`COLUMNS`: planned and executed states, both
    (T+1, n) (the model's predicted states and what running the plan gave: the simulator's
    on mazes, the rollout of the controls elsewhere). Values are floats or None."""
    xy = env.positions(planned.detach().cpu().double()).numpy()
    done = env.positions(executed.detach().cpu().double()).numpy()
    if not (np.isfinite(xy).all() and np.isfinite(done).all()):
        return dict.fromkeys(COLUMNS)
    inside = in_walls(env.grid, xy) if isinstance(env, MazeEnv) else in_obstacles(formula, xy)
    mean_gap, max_gap = gap(xy, done)
    return {"plan_longest_step": longest_step(xy),
            "plan_in_obstacles": None if inside is None else float(inside.mean()),
            "plan_gap_mean": mean_gap, "plan_gap_max": max_gap}


def summarize_quality(rows: list[dict]) -> dict:
    """Over the rows of one split: the median longest step, the mean share in obstacles and the
    mean of the mean gaps, each over the rows that have the value (None where none has)."""
    def values(key: str) -> list[float]:
        return [r[key] for r in rows if r.get(key) is not None and math.isfinite(r[key])]

    steps, shares, gaps = values("plan_longest_step"), values("plan_in_obstacles"), values("plan_gap_mean")
    return {"plan_longest_step_median": float(np.median(steps)) if steps else None,
            "plan_in_obstacles_mean": float(np.mean(shares)) if shares else None,
            "plan_gap_mean": float(np.mean(gaps)) if gaps else None}
