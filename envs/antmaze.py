"""AntMaze (gymnasium-robotics ``AntMaze_Large-v5``, 27-dim observation without contact
forces): the 8-joint ant in the large maze, 0.05 s a step (frame skip 5), horizon 512.

Stored state: the torso xy only, in the cell units of :mod:`envs.maze` (the simulator's
metres divided by ``maze_size_scaling`` = 4, so a cell has side 1.0 as in PointMaze).
Control: the 8 joint torques (actions in [-1, 1]). The ant's full 27-dim observation is not
stored: a plan's controls are not replayed open loop but its xy are tracked.

Low-level control comes from :mod:`envs.ant_control` (``make_ant_sim``, ``make_controller``,
``follow_waypoints``): demonstrations follow the A* tour cell by cell, execution of a plan
follows its planned xy subsampled to points ``execute_spacing`` apart (about a cell, the
spacing the controller is made for). A run in which the ant flips over is not kept. Tours are
at most 6 cells (kept from the first policy, which walked about one cell in 50-60 steps; the shipped controller reaches 54 of 62 bench_ant.py tasks of 7-8 cells in 512 steps). gymnasium and mujoco
(``[maze]`` extra) are imported on first use.
"""

from __future__ import annotations

import atexit
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch
from torch import Tensor

from envs.base import register
from envs.maze_specs import MAZE_EXTRA, MazeEnv, MazeScene

_SIM: dict[str, object] = {}  # one simulator and controller per process and controller name


def ant_sim(controller: str):
    """The process's ant simulator and a ``controller`` (``"policy"`` or ``"mppi"``)."""
    if "sim" not in _SIM:
        try:
            from envs.ant_control import make_ant_sim
        except ImportError as exc:
            raise ImportError(MAZE_EXTRA) from exc
        _SIM["sim"] = make_ant_sim(seed=0)
        atexit.register(_SIM["sim"].close)
    if controller not in _SIM:
        from envs.ant_control import make_controller

        _SIM[controller] = make_controller(controller)
    return _SIM["sim"], _SIM[controller]


@register
@dataclass(frozen=True)
class AntMazeEnv(MazeEnv):
    name: ClassVar[str] = "antmaze"
    state_dim: ClassVar[int] = 2
    control_dim: ClassVar[int] = 8
    sim_scaling: ClassVar[float] = 4.0
    every_cell: ClassVar[bool] = True  # the controller is made for waypoints one cell apart
    dt: float = 0.05
    control_limit: tuple[float, ...] = (1.0,) * 8
    maze: MazeScene = MazeScene(max_tour=6)
    controller: str = "policy"
    switch_radius: float = 0.45  # metres: the next waypoint is taken within this of the current
    execute_spacing: float = 0.75  # executing a plan: waypoints this far apart (cell units) on it

    def _follow(self, x0: np.ndarray, waypoints: np.ndarray) -> dict:
        """``follow_waypoints`` from xy x0 (2,) over waypoints (k, 2), cell units in and out."""
        from envs.ant_control import follow_waypoints

        sim, controller = ant_sim(self.controller)
        sim.reset_to(np.asarray(x0[:2], dtype=np.float64) * self.sim_scaling)
        out = follow_waypoints(sim, controller, np.asarray(waypoints) * self.sim_scaling,
                               steps=self.horizon, switch_radius=self.switch_radius)
        return {**out, "xy": out["xy"] / self.sim_scaling}

    def track_tour(self, x0: np.ndarray, waypoints: np.ndarray, goal: np.ndarray):
        """-> states (T+1, 2) xy, controls (T, 8), False if the ant flipped over."""
        out = self._follow(x0, waypoints)
        return out["xy"], out["actions"], not out["flipped"]

    def execute(self, x0: Tensor, states: Tensor, controls: Tensor) -> Tensor:
        """Track a plan's xy: x0 (2,), planned states (T+1, 2), controls (T, 8, unused) ->
        executed xy (T+1, 2) on the plan's device."""
        waypoints = spaced_waypoints(states.detach().cpu().double().numpy()[:, :2], self.execute_spacing)
        out = self._follow(x0.detach().cpu().double().numpy(), waypoints)
        return torch.as_tensor(out["xy"], dtype=states.dtype, device=states.device)


def spaced_waypoints(xy: np.ndarray, spacing: float) -> np.ndarray:
    """Points of a path xy (L, 2), each the first at least ``spacing`` from the one before
    (the start excluded), and the path's end: (k, 2)."""
    out, last = [], xy[0]
    for p in xy[1:]:
        if np.linalg.norm(p - last) >= spacing:
            out.append(p)
            last = p
    if not out or np.linalg.norm(out[-1] - xy[-1]) > 0:
        out.append(xy[-1])
    return np.array(out)
