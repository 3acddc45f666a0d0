"""AntMaze simulator wrapper: place the ant anywhere, step it, read its state.

World frame (used by everything in ``envs.ant_control``): the gymnasium-robotics maze frame of
``AntMaze_Large-v5``. A maze cell (row, col) has its centre at
``x = (col + 0.5) * s - x_center``, ``y = y_center - (row + 0.5) * s`` with ``s =
maze_size_scaling = 4`` metres, ``x_center = map_width * s / 2``, ``y_center = map_length * s / 2``
(``env.unwrapped.maze.cell_rowcol_to_xy``). Row 0 is the top (largest y). For the default large
maze (9 rows x 12 columns) x spans [-24, 24] and y spans [-18, 18]. The torso xy is
``qpos[0:2]`` of the MuJoCo model, which is in this frame.

The observation is the 27-dim AntMaze observation (``include_cfrc_ext_in_observation=False``):
``[z, quat(w, x, y, z), 8 joint angles, 14 velocities (qvel)]`` — the torso xy is excluded.
"""

from __future__ import annotations

import os
import shutil
import tempfile

import numpy as np

ENV_ID = "AntMaze_Large-v5"
FRAME_SKIP = 5
INSTALL_HINT = 'the AntMaze controller needs the maze extra: pip install -e ".[maze]"'


def _imports():
    try:
        import gymnasium as gym
        import gymnasium_robotics
        import mujoco
    except ImportError as err:  # pragma: no cover - depends on the install
        raise ImportError(f"{INSTALL_HINT} ({err})") from err
    gym.register_envs(gymnasium_robotics)
    return gym, mujoco


def up_z(quat: np.ndarray) -> np.ndarray:
    """z component of the torso's up axis; ``quat`` (..., 4) as (w, x, y, z) -> (...)."""
    return 1.0 - 2.0 * (quat[..., 1] ** 2 + quat[..., 2] ** 2)


class AntSim:
    """One AntMaze ant, stepped directly through MuJoCo (same physics as ``env.step``).

    Attributes:
        env: the gymnasium env (``AntMaze_Large-v5``); ``env.unwrapped.maze`` is the maze.
        model, data: the ant's ``MjModel`` / ``MjData`` (``env.unwrapped.ant_env``).
    """

    FLIP_UP_Z = 0.0  # flipped(): torso up axis below horizontal

    def __init__(self, env, mujoco_module):
        self.env = env
        self._mj = mujoco_module
        ant = env.unwrapped.ant_env
        self.model, self.data = ant.model, ant.data
        self.frame_skip = ant.frame_skip
        self.init_qpos = ant.init_qpos.copy()
        self.maze = env.unwrapped.maze

    def reset_to(self, xy: np.ndarray, yaw: float = 0.0) -> np.ndarray:
        """Place the ant upright and at rest with its torso at world ``xy`` (2,); return obs (27,).

        ``yaw`` (radians, about +z; 0 = the env's default heading) turns the torso in place.
        """
        mj = self._mj
        mj.mj_resetData(self.model, self.data)
        qpos = self.init_qpos.copy()
        qpos[:2] = np.asarray(xy, dtype=float)
        qpos[3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        self.data.qpos[:] = qpos
        self.data.qvel[:] = 0.0
        mj.mj_forward(self.model, self.data)
        return self.obs()

    def obs(self) -> np.ndarray:
        """The 27-dim observation: qpos[2:] (13) then qvel (14)."""
        return np.concatenate([self.data.qpos[2:], self.data.qvel]).astype(np.float64)

    def xy(self) -> np.ndarray:
        """(2,) torso position in the world (maze) frame."""
        return self.data.qpos[:2].copy()

    def step(self, action: np.ndarray) -> np.ndarray:
        """Apply ``action`` (8,) in [-1, 1] for one env step (``frame_skip`` physics steps); obs (27,)."""
        self.data.ctrl[:] = np.clip(action, -1.0, 1.0)
        self._mj.mj_step(self.model, self.data, nstep=self.frame_skip)
        return self.obs()

    def up_z(self) -> float:
        return float(up_z(self.data.qpos[3:7]))

    def flipped(self) -> bool:
        """True when the torso's up axis points below the horizontal."""
        return self.up_z() < self.FLIP_UP_Z

    def get_state(self) -> np.ndarray:
        """Full physics state (``mjSTATE_FULLPHYSICS``) as a flat array."""
        mj = self._mj
        spec = mj.mjtState.mjSTATE_FULLPHYSICS
        state = np.empty(mj.mj_stateSize(self.model, spec))
        mj.mj_getState(self.model, self.data, state, spec)
        return state

    def close(self) -> None:
        if self.env is not None:
            self.env.close()
            self.env = None


def make_ant_sim(maze_map=None, seed: int = 0) -> AntSim:
    """Build an ``AntSim`` for ``AntMaze_Large-v5`` (or a custom ``maze_map``: list of rows of 0/1).

    gymnasium-robotics writes the maze XML next to a temporary directory and never deletes it;
    here it is written inside a private ``TemporaryDirectory`` that is removed once the model is
    loaded, so nothing is left in the system temp folder.
    """
    gym, mujoco = _imports()
    kwargs = {"include_cfrc_ext_in_observation": False}
    if maze_map is not None:
        kwargs["maze_map"] = [list(row) for row in maze_map]
    private = tempfile.mkdtemp(prefix="ant_control_")
    saved = tempfile.tempdir
    try:
        tempfile.tempdir = private  # the env writes dirname(TemporaryDirectory()) = private
        env = gym.make(ENV_ID, **kwargs)
    finally:
        tempfile.tempdir = saved
        shutil.rmtree(private, ignore_errors=True)
    path = getattr(env.unwrapped, "tmp_xml_file_path", None)
    if path and os.path.exists(path):  # in case the env wrote it elsewhere
        os.remove(path)
    # No env.reset(): the maze env's reset loops forever on maps with a single free cell, and
    # AntSim.reset_to sets the whole state itself. ``seed`` seeds the env's own generator only.
    env.unwrapped.np_random = np.random.default_rng(seed)
    return AntSim(env, mujoco)
