"""PointMaze (gymnasium-robotics ``PointMaze_Large-v3``): a force-actuated point mass in the
large maze. State (x, y, vx, vy), control the 2-D action in [-1, 1] (force = 100 x action,
velocity clipped to +-5 by the simulator), 0.01 s a step, horizon 512.

The maze's ``maze_size_scaling`` is 1, so the simulator's xy are the cell units of
:mod:`envs.maze` unchanged. Demonstrations: a PD controller on the A* tour's waypoints;
execution of a plan: the same PD law tracking the planned states step by step, with the
planned controls as feed-forward.

gymnasium and mujoco (the ``[maze]`` extra) are imported only when a simulator is needed.
"""

from __future__ import annotations

import atexit
import os
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch
from torch import Tensor

from envs.base import register
from envs.maze_specs import MAZE_EXTRA, MazeEnv

GYM_ID = "PointMaze_Large-v3"
_SIM: dict[str, object] = {}  # one simulator per process


def point_sim():
    """The process's PointMaze simulator (``PointEnv`` of a ``PointMaze_Large-v3``), made on
    first use; the MJCF file gymnasium-robotics writes to the temp folder is deleted at once."""
    if "env" not in _SIM:
        try:
            import gymnasium as gym
            import gymnasium_robotics
        except ImportError as exc:
            raise ImportError(MAZE_EXTRA) from exc
        gym.register_envs(gymnasium_robotics)
        env = gym.make(GYM_ID, continuing_task=True, reset_target=False)
        _remove(env.unwrapped.tmp_xml_file_path)
        env.reset(seed=0)
        _SIM["env"] = env
        atexit.register(env.close)
    return _SIM["env"].unwrapped.point_env


def _remove(path: str) -> None:
    try:
        os.remove(path)
    except FileNotFoundError:
        pass


@dataclass(frozen=True)
class PDGains:
    """Waypoint PD law ``clip(kp (w - p) - kd v)``; the next waypoint is taken once within
    ``turn_radius`` of a corner or ``goal_radius`` of a goal cell (L2). Tracking a plan uses
    ``track_kp``/``track_kd`` on the error to the planned state, plus the planned control."""

    kp: float = 5.0
    kd: float = 0.5
    turn_radius: float = 0.8
    goal_radius: float = 0.2
    track_kp: float = 10.0
    track_kd: float = 4.0


@register
@dataclass(frozen=True)
class PointMazeEnv(MazeEnv):
    name: ClassVar[str] = "pointmaze"
    state_dim: ClassVar[int] = 4
    control_dim: ClassVar[int] = 2
    sim_scaling: ClassVar[float] = 1.0
    dt: float = 0.01  # the simulator's step: p_{t+1} = p_t + dt * v_{t+1} (checked on demonstrations)
    gains: PDGains = PDGains()

    def states_from_positions(self, positions: Tensor) -> Tensor:
        """Planned positions (B, T + 1, 2) -> states (B, T + 1, 4): each velocity the one
        that reaches the next position in a step (v_{t+1} = (p_{t+1} - p_t) / dt, the
        simulator's own relation), the first velocity 0 (the planner replaces the first state
        by x0)."""
        velocity = torch.diff(positions, dim=1) / self.dt
        velocity = torch.cat([torch.zeros_like(velocity[:, :1]), velocity], dim=1)
        return torch.cat([positions, velocity], dim=-1)

    def start_state(self, position: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return np.array([position[0], position[1], 0.0, 0.0])

    def _reset(self, x0: np.ndarray):
        """The simulator, fully reset (no warm start or time carried over from an earlier run,
        so a run does not depend on what ran before it) and placed at x0 (4,); obs (4,)."""
        sim = point_sim()  # first: it names the extra if mujoco is missing
        import mujoco

        mujoco.mj_resetData(sim.model, sim.data)
        sim.set_state(np.asarray(x0[:2], dtype=np.float64), np.asarray(x0[2:4], dtype=np.float64))
        return sim, np.concatenate([sim.data.qpos, sim.data.qvel])

    def track_tour(self, x0: np.ndarray, waypoints: np.ndarray, goal: np.ndarray):
        """PD on the current waypoint; the last one is held. -> states (T+1, 4), controls (T, 2), True."""
        g = self.gains
        sim, obs = self._reset(x0)
        radius = np.where(goal, g.goal_radius, g.turn_radius)
        states, controls, k = [obs], [], 0
        for _ in range(self.horizon):
            p, v = obs[:2], obs[2:]
            while k < len(waypoints) - 1 and np.linalg.norm(waypoints[k] - p) < radius[k]:
                k += 1
            u = np.clip(g.kp * (waypoints[k] - p) - g.kd * v, -1.0, 1.0)
            obs = sim.step(u)[0]
            states.append(obs)
            controls.append(u)
        return np.array(states), np.array(controls), True

    def execute(self, x0: Tensor, states: Tensor, controls: Tensor) -> Tensor:
        """Track a plan in the simulator: x0 (4,), planned states (T+1, 4), controls (T, 2) ->
        executed states (T+1, 4), float32 on the plan's device."""
        g = self.gains
        plan = states.detach().cpu().double().numpy()
        ff = controls.detach().cpu().double().numpy()
        sim, obs = self._reset(x0.detach().cpu().double().numpy())
        out = [obs]
        for t in range(len(ff)):
            error = plan[t] - obs
            u = np.clip(ff[t] + g.track_kp * error[:2] + g.track_kd * error[2:], -1.0, 1.0)
            obs = sim.step(u)[0]
            out.append(obs)
        return torch.as_tensor(np.array(out), dtype=states.dtype, device=states.device)
