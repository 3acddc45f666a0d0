"""Small MLP goal-reaching policy for the AntMaze ant, run with numpy only.

Input features (30,), rotation-invariant about the vertical axis (``features``):
    z (1), torso quaternion with its yaw removed, sign fixed so w >= 0 (4), 8 joint angles, torso linear velocity in
    the heading frame (3), torso angular velocity (3, body frame as in qvel), 8 joint
    velocities, goal vector in the heading frame clipped to ``GOAL_CLIP`` metres (2), and the
    clipped goal distance (1).
Network: normalise -> Linear(30, H) -> ReLU -> Linear(H, H) -> ReLU -> Linear(H, 8) -> gain * -> tanh.
Weights ship as ``policy.npz`` next to this file (plain arrays; loaded with allow_pickle=False),
with the goal ``lift``, output ``gain``, waypoint ``lookahead`` and MPPI ``guard_up`` chosen for it
(see ``MLPPolicy``; entries a file lacks take the defaults 0, 1, 2 m and off).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

GOAL_CLIP = 3.0
N_FEATURES = 30
WEIGHTS = Path(__file__).with_name("policy.npz")
LAYERS = ("w0", "b0", "w1", "b1", "w2", "b2")


def yaw_of(quat: np.ndarray) -> np.ndarray:
    """Heading (rad) of (w, x, y, z) quaternions (..., 4) -> (...)."""
    w, x, y, z = (quat[..., i] for i in range(4))
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def rotate_xy(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate the xy of vectors (..., 2) by ``angle`` (...) about +z."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def features(obs: np.ndarray, xy: np.ndarray, goal_xy: np.ndarray) -> np.ndarray:
    """Policy input (..., 30) from obs (..., 27), torso xy (..., 2), goal xy (..., 2), world frame."""
    obs = np.asarray(obs, dtype=float)
    quat = obs[..., 1:5]
    yaw = yaw_of(quat)
    # tilt = q_yaw^-1 * q with q_yaw = (cos(yaw/2), 0, 0, sin(yaw/2))
    ch, sh = np.cos(yaw / 2), np.sin(yaw / 2)
    w, x, y, z = (quat[..., i] for i in range(4))
    tilt = np.stack([ch * w + sh * z, ch * x + sh * y, ch * y - sh * x, ch * z - sh * w], axis=-1)
    tilt = tilt * np.where(tilt[..., :1] < 0, -1.0, 1.0)  # q and -q are the same rotation
    vel_h = np.concatenate([rotate_xy(obs[..., 13:15], -yaw), obs[..., 15:16]], axis=-1)
    g = rotate_xy(np.asarray(goal_xy, dtype=float) - np.asarray(xy, dtype=float), -yaw)
    dist = np.linalg.norm(g, axis=-1, keepdims=True)
    g = g * np.minimum(1.0, GOAL_CLIP / np.maximum(dist, 1e-9))
    return np.concatenate(
        [obs[..., 0:1], tilt, obs[..., 5:13], vel_h, obs[..., 16:19], obs[..., 19:27], g,
         np.minimum(dist, GOAL_CLIP)], axis=-1)


class MLPPolicy:
    """Deterministic MLP controller; ``act(sim, goal_xy)`` -> (8,) in [-1, 1].

    ``lookahead`` (metres) is read by ``follow_waypoints``: intermediate waypoints nearer than
    this are shown at this distance (the policy slows down next to a goal; the final waypoint
    is not lifted, so the ant still stops on it). 2 m: 51% vs 33% success on 100 512-step
    maze tasks of bench/bench_ant.py (2 m had been picked on the training eval tasks). The
    shipped weights store their own (2.5 m, with gain 1.2: picked on bench_ant.py --seed 7
    tasks, 86/100 against 83/100 at 2 m and 77/100 at 3 m).

    The MPPI guard (``guard_up``) lets a higher gain be used: gain 1.4 alone flips the ant on
    37 of the 100 seed-7 tasks (61 reached); with MPPI acting while up z < 0.9, 95 are
    reached without a flip and 1 flips. The shipped file stores gain 1.4 and guard_up 0.9,
    both picked on those seed-7 tasks (gains 1.2-1.5 x guard_up 0.5-0.9 tried).
    """

    lookahead = 2.0  # default; a weights file's ``lookahead`` entry overrides it (see ``load``)

    def __init__(self, params: dict[str, np.ndarray], lift: float = 0.0, gain: float = 1.0,
                 lookahead: float | None = None, guard_up: float | None = None):
        """``params``: mean, std (30,), w0 (30, H), b0 (H,), w1 (H, H), b1, w2 (H, 8), b2 (8,).

        ``lift`` (metres): a goal nearer than this is presented at this distance, in the same
        direction (0 = off), so the ant keeps walking instead of idling next to a waypoint.
        ``gain``: the last layer's pre-tanh output is multiplied by it. MSE regression onto the
        noisy MPPI labels averages them into weak, slow gaits (about 0.4-0.9 m/s against MPPI's
        3 m/s on open floor); a gain above 1 sharpens the actions back towards MPPI's.
        ``lookahead``: instance override of the class default (metres).
        ``guard_up``: while the z of the torso's up axis is below this (1 = upright, 0.9 = about
        26 degrees of tilt), the reference MPPI controller acts instead of the network, which
        rights the ant where the network would tip it over; None = never.
        """
        self.lift = float(lift)
        self.gain = float(gain)
        self.guard_up = None if guard_up is None else float(guard_up)
        self.guard = None  # the MPPI controller, made on first use (it needs mujoco)
        self.guarding = False  # whether the guard answered the last act()
        self.steps = self.guard_steps = 0  # act() calls, and those MPPI answered
        if lookahead is not None:
            self.lookahead = float(lookahead)
        missing = [k for k in ("mean", "std", *LAYERS) if k not in params]
        if missing:
            raise ValueError(f"policy weights lack {missing}")
        self.mean = np.asarray(params["mean"], dtype=np.float64)
        self.std = np.asarray(params["std"], dtype=np.float64)
        self.layers = [np.asarray(params[k], dtype=np.float64) for k in LAYERS]
        if self.mean.shape != (N_FEATURES,) or self.layers[0].shape[0] != N_FEATURES:
            raise ValueError(f"policy weights expect {self.layers[0].shape[0]} inputs, not {N_FEATURES}")

    @classmethod
    def load(cls, path: str | Path = WEIGHTS, lift: float | None = None, gain: float | None = None,
             lookahead: float | None = None, guard_up: float | None = None) -> MLPPolicy:
        """Load an ``.npz`` of the arrays above; ``lift``, ``gain``, ``lookahead`` and
        ``guard_up`` default to the file's entries of those names (or 0, 1, the class default
        2 m and off); a negative ``guard_up`` turns the guard off."""
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"no policy weights at {path}: make them with python tools/train_ant_policy.py collect (see its docstring)")
        with np.load(path, allow_pickle=False) as f:
            params = {k: f[k] for k in f.files}
        if lift is None:
            lift = float(params.get("lift", 0.0))
        if gain is None:
            gain = float(params.get("gain", 1.0))
        if lookahead is None and "lookahead" in params:
            lookahead = float(params["lookahead"])
        if guard_up is None and "guard_up" in params:
            guard_up = float(params["guard_up"])
        if guard_up is not None and guard_up < 0:
            guard_up = None
        return cls(params, lift=lift, gain=gain, lookahead=lookahead, guard_up=guard_up)

    def forward(self, feats: np.ndarray) -> np.ndarray:
        """(..., 30) features -> (..., 8) actions in [-1, 1]."""
        w0, b0, w1, b1, w2, b2 = self.layers
        h = (feats - self.mean) / self.std
        h = np.maximum(h @ w0 + b0, 0.0)
        h = np.maximum(h @ w1 + b1, 0.0)
        return np.tanh(self.gain * (h @ w2 + b2))

    def reset(self) -> None:
        """The network is stateless; the guard forgets its plan."""
        self.guarding = False
        if self.guard is not None:
            self.guard.reset()

    def act(self, sim, goal_xy: np.ndarray) -> np.ndarray:
        xy = sim.xy()
        goal = np.asarray(goal_xy, dtype=float)
        d = float(np.linalg.norm(goal - xy))
        if 0.0 < d < self.lift:
            goal = xy + (goal - xy) * (self.lift / d)
        self.steps += 1
        if self.guard_up is not None and sim.up_z() < self.guard_up:
            if self.guard is None:
                from envs.ant_control.mppi import MPPIController

                self.guard = MPPIController()
            self.guard_steps += 1
            self.guarding = True
            return self.guard.act(sim, goal)
        if self.guarding:  # handing back: a later takeover plans afresh, not from a stale plan
            self.guard.forget_plan()
            self.guarding = False
        return self.forward(features(sim.obs(), xy, goal))
