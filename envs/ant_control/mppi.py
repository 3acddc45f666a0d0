"""Reference MPPI goal-reaching controller for the AntMaze ant (sampling in MuJoCo itself).

Each call to ``act``: read the full physics state of the sim, roll out ``samples`` open-loop
action sequences of ``horizon`` env steps with ``mujoco.rollout`` (sample 0 is the noiseless
nominal, the others nominal + N(0, sigma) clipped to [-1, 1]), score them with

    cost = mean_t (d_t - d0) + 2 (d_H - d0) + 2 sum_t max(0, 0.7 - up_z_t)
           + 5 sum_t [max(0, 0.35 - z_t) + max(0, z_t - 0.9)] + 0.02 sum_t |u_t|^2

(d_t: torso distance to the goal after env step t, d0: now; z: torso height; up_z: z of the
torso's up axis), weight them ``exp(-temperature * (cost - min) / std)``, average into the new
nominal, execute its first action, then shift the nominal and append zeros.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from envs.ant_control.sim import AntSim, up_z


@dataclass
class MPPIConfig:
    samples: int = 16
    horizon: int = 10  # env steps (each = frame_skip physics steps)
    sigma: float = 0.8
    temperature: float = 5.0
    up_min: float = 0.7
    z_min: float = 0.35
    z_max: float = 0.9
    w_final: float = 2.0
    w_up: float = 2.0
    w_z: float = 5.0
    w_u: float = 0.02


class MPPIController:
    """Stateful MPPI controller (keeps a nominal action sequence (horizon, 8) between calls)."""

    def __init__(self, config: MPPIConfig | None = None, seed: int = 0):
        import mujoco
        import mujoco.rollout

        self.config = config or MPPIConfig()
        self.seed = seed
        self._mj = mujoco
        self._roller = mujoco.rollout.Rollout(nthread=0)  # run on the calling thread
        self._data = None  # scratch MjData, made for the first sim seen
        self._model = None
        self.reset()

    def reset(self) -> None:
        """Forget the nominal plan and reseed the sampling noise."""
        self.forget_plan()
        self.rng = np.random.default_rng(self.seed)

    def forget_plan(self) -> None:
        """Start the next call from a zero nominal plan (the noise stream goes on)."""
        self.nominal = np.zeros((self.config.horizon, 8))

    def _scratch(self, sim: AntSim):
        if self._model is not sim.model:
            self._model, self._data = sim.model, self._mj.MjData(sim.model)
        return self._data

    def sample_controls(self) -> np.ndarray:
        """(samples, horizon, 8) action sequences; sample 0 is the nominal."""
        c = self.config
        noise = self.rng.normal(0.0, c.sigma, size=(c.samples, c.horizon, 8))
        noise[0] = 0.0
        return np.clip(self.nominal[None] + noise, -1.0, 1.0)

    def rollout(self, sim: AntSim, controls: np.ndarray) -> np.ndarray:
        """Simulate ``controls`` (S, H, 8) from the sim's state; qpos after each env step (S, H, 15)."""
        k = sim.frame_skip
        physics = np.repeat(controls, k, axis=1)  # (S, H * k, 8): hold each action k steps
        state0 = sim.get_state()[None]
        data = self._scratch(sim)
        states, _ = self._roller.rollout(self._model, data, state0, physics)
        qpos = states[:, k - 1 :: k, 1 : 1 + sim.model.nq]  # skip the time entry
        return qpos

    def costs(self, qpos: np.ndarray, controls: np.ndarray, xy0: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Cost (S,) of each sample from its qpos trajectory (S, H, 15) and controls (S, H, 8)."""
        c = self.config
        d0 = np.linalg.norm(xy0 - goal)
        d = np.linalg.norm(qpos[..., :2] - goal, axis=-1) - d0  # (S, H)
        z = qpos[..., 2]
        up = up_z(qpos[..., 3:7])
        return (
            d.mean(axis=1)
            + c.w_final * d[:, -1]
            + c.w_up * np.maximum(0.0, c.up_min - up).sum(axis=1)
            + c.w_z * (np.maximum(0.0, c.z_min - z) + np.maximum(0.0, z - c.z_max)).sum(axis=1)
            + c.w_u * (controls**2).sum(axis=(1, 2))
        )

    def act(self, sim: AntSim, goal_xy: np.ndarray) -> np.ndarray:
        """One MPPI update; returns the action (8,) in [-1, 1] to execute now."""
        goal = np.asarray(goal_xy, dtype=float)
        controls = self.sample_controls()
        cost = self.costs(self.rollout(sim, controls), controls, sim.xy(), goal)
        scaled = (cost - cost.min()) / (cost.std() + 1e-8)
        w = np.exp(-self.config.temperature * scaled)
        w /= w.sum()
        plan = np.einsum("s,sha->ha", w, controls)
        action = plan[0].copy()
        self.nominal = np.concatenate([plan[1:], np.zeros((1, 8))])
        return action
