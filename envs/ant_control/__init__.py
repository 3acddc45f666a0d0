"""Low-level goal-reaching control of the AntMaze ant (issue #7).

World frame: the gymnasium-robotics maze frame of ``AntMaze_Large-v5`` (see ``sim``): cell
(row, col) has its centre at ``((col + 0.5) * 4 - 24, 18 - (row + 0.5) * 4)`` metres in the
default 9 x 12 large maze (``env.unwrapped.maze.cell_rowcol_to_xy``; maze_size_scaling 4).

    sim = make_ant_sim()                      # AntMaze_Large-v5, 27-dim obs
    sim.reset_to(xy)                          # upright, at rest
    out = follow_waypoints(sim, make_controller("policy"), waypoints, steps=512)

Controllers (bench/bench_ant.py, 512-step A* tasks of 1-8 cells in the large maze, one core):
``"policy"``, a 30-256-256-8 MLP distilled from MPPI by DAgger (numpy only; output gain 1.4,
2.5 m lookahead) with MPPI taking over while the torso tilts more than about 26 degrees
(``guard_up`` 0.9, 3% of the steps): 91.5% success without a flip (3% flips), about 1 s a
demonstration; the network alone (gain 1.2, ``guard_up=-1``): 84%, 0.2 s. ``"mppi"``, the
reference sampling controller: 90-100% success, no flips, about 23 s a demonstration.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from envs.ant_control.sim import AntSim, make_ant_sim

__all__ = [
    "AntSim",
    "Controller",
    "follow_waypoints",
    "make_ant_sim",
    "make_controller",
]


class Controller(Protocol):
    def reset(self) -> None: ...

    def act(self, sim: AntSim, goal_xy: np.ndarray) -> np.ndarray: ...


def make_controller(name: str = "policy", seed: int = 0) -> Controller:
    """``"policy"``: the shipped MLP (``policy.npz``); ``"mppi"``: the reference MPPI controller."""
    if name == "policy":
        from envs.ant_control.policy import MLPPolicy

        return MLPPolicy.load()
    if name == "mppi":
        from envs.ant_control.mppi import MPPIController

        return MPPIController(seed=seed)
    raise ValueError(f"unknown controller {name!r}: use 'policy' or 'mppi'")


def _target(xy: np.ndarray, waypoint: np.ndarray, intermediate: bool, lookahead: float) -> np.ndarray:
    """The goal (2,) shown to the controller for ``waypoint`` (2,) from torso ``xy`` (2,)."""
    d = float(np.linalg.norm(waypoint - xy))
    if intermediate and 0.0 < d < lookahead:
        return xy + (waypoint - xy) * (lookahead / d)
    return waypoint


def follow_waypoints(sim: AntSim, controller: Controller, waypoints: np.ndarray, steps: int,
                     switch_radius: float = 0.45) -> dict:
    """Run exactly ``steps`` env steps steering to ``waypoints`` (K, 2) in turn.

    The target moves to the next waypoint once the torso is within ``switch_radius``; the last
    one is held. A controller with a ``lookahead`` attribute (metres; the MLP policy) is shown
    an intermediate waypoint nearer than that at that distance, in its direction, so it keeps
    walking through it; the last waypoint is always shown as it is. Returns ``{"xy": (steps + 1, 2), "actions": (steps, 8), "obs": (steps + 1, 27),
    "reached": final xy within switch_radius of the last waypoint, "flipped": ever flipped,
    "success": reached and never flipped (what bench_ant.py and tools/train_ant_policy.py count)}``.
    """
    waypoints = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    lookahead = float(getattr(controller, "lookahead", 0.0))
    if len(waypoints) == 0:
        raise ValueError("follow_waypoints needs at least one waypoint")
    xy = np.empty((steps + 1, 2))
    obs = np.empty((steps + 1, 27))
    actions = np.empty((steps, 8))
    xy[0], obs[0] = sim.xy(), sim.obs()
    k, flipped = 0, False
    controller.reset()
    for t in range(steps):
        while k < len(waypoints) - 1 and np.linalg.norm(xy[t] - waypoints[k]) < switch_radius:
            k += 1
        actions[t] = np.clip(controller.act(sim, _target(xy[t], waypoints[k], k < len(waypoints) - 1,
                                                         lookahead)), -1.0, 1.0)
        obs[t + 1] = sim.step(actions[t])
        xy[t + 1] = sim.xy()
        flipped = flipped or sim.flipped()
    reached = bool(np.linalg.norm(xy[-1] - waypoints[-1]) < switch_radius)
    return {"xy": xy, "actions": actions, "obs": obs, "reached": reached, "flipped": flipped,
            "success": reached and not flipped}
