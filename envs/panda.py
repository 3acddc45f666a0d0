"""Franka Panda arm (paper appendix A.1): state = 7 joint angles q, control = 7 joint
velocities u, ``q_{t+1} = clip(q_t + u_t dt)`` with dt 0.05 s, horizon 64.

The paper gives the start configuration and the joint limits (the URDF's soft limits), used
here as they are. The predicates read the end-effector (``panda_grasptarget``, the point
between the fingertips) by batched, differentiable forward kinematics (pytorch-kinematics)
of pybullet_data's ``franka_panda/panda.urdf``, the URDF the scene loads, with the base at
``BASE``. Goals are cubes on the table, obstacles spheres on it and in mid-air.

Units: the scene and FK are in metres, but STL lengths (atoms, ``positions``, robustness)
are in decimetres (``UNIT`` = 0.1 m per STL unit). Then the objects (cube sides 0.6-1.0,
sphere radii 0.5-1.0) have the sizes of Linear's, and every length-valued default tuned on
Linear (the solver's margin 0.5 and stop_rho 0.25, temperature tau 20, Grad's settings, the
guidance losses) applies unchanged.

The solver adds :meth:`PandaEnv.penalty` (buffered joint limits, table clearance and
penetration of obstacle spheres by points along the links); a demonstration is kept only if
:meth:`PandaEnv.feasible` (limits, table clearance). Objects go within ``REACH`` of the base
(the table's far corners are out of the arm's reach) and clear of the start pose.

The classical methods default to the paper's Panda iterations here (``method_defaults``:
Grad-lite 50, Grad 150, CEM 200), and ``ablate data env=panda`` to 4 starts x 4 inits with an
early stop at robustness 0.1 and smooth, large initial controls (``solver_defaults``: 8 knots
at scale 1.0): about 3.9x the generic 8 x 8's solved specifications per second, and the
partial-order template solved 10 of 16 times instead of 2 (with the small default init, about
half the failures visited the goals in the wrong order: docs/benchmarks.md).

pybullet and pytorch-kinematics (the ``[panda]`` extra) are imported only when needed, so
``import envs`` works without them.
"""

from __future__ import annotations

import contextlib
import functools
import io
import math
import weakref
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch
from torch import Tensor

from ablate.stl import Atom, Formula
from ablate.stl.formula import Cube, Sphere
from ablate.stl.polarity import atom_polarity
from ablate.stl.templates import SceneConfig, build_formula, check_template
from envs.base import Env, Task, register

UNIT = 0.1  # metres per STL length unit
BASE = (0.0, 0.0, 0.6)  # robot base in the world (m)
TABLE_TOP = 0.625  # table.urdf's top surface at z = 0.6 + 0.05 / 2 (REFERENCE rounds to 0.62)
TABLE_XY = ((0.0, -0.75), (0.9, 0.75))  # where objects go (m), within the table top
REACH = (0.3, 0.8)  # horizontal distance of object centers from the base (m): within reach
AIR = 0.5  # a mid-air sphere's bottom is up to this far above the table (m)
START_GAP = 0.08  # free space between objects and the start pose's body points (m)
Q_START = (0.0, 0.0, 0.0, -2.0, 0.0, 1.8675, 0.0)
Q_LOWER = (-2.8972, -1.7628, -2.8972, -3.0718, -2.8972, -0.0175, -2.8972)
Q_UPPER = (2.8972, 1.7628, 2.8972, -0.0698, 2.8972, 3.7525, 2.8972)
EE = "panda_grasptarget"
# Frames whose origins (and the midpoints between neighbours) stand for the arm's body,
# each with a radius (m); the end-effector is the last.
FRAMES = ("panda_link3", "panda_link4", "panda_link5", "panda_link7", "panda_hand", EE)
FRAME_RADIUS = (0.06, 0.06, 0.06, 0.05, 0.05, 0.01)
SAFETY = 0.02  # the penalty keeps body points this much further off the table and spheres (m)
LIMIT_BUFFER = 0.05  # the penalty keeps joints this far (rad) inside their limits
INSTALL = 'the Panda env needs the [panda] extra: pip install -e ".[panda]"'
START_EE = (0.5252, 0.0, 0.9424)  # end-effector at Q_START (m), rounded; a test checks it
# Timing, counts and sizes in STL units. Objects are placed by PandaEnv.place (the generic
# placement knows neither the table nor the arm); start_* only feed the solver's unused
# start positions (Panda's start states are joint configurations).
SCENE = SceneConfig(
    lower=(TABLE_XY[0][0] / UNIT, TABLE_XY[0][1] / UNIT, TABLE_TOP / UNIT),
    upper=(TABLE_XY[1][0] / UNIT, TABLE_XY[1][1] / UNIT, (TABLE_TOP + AIR + 0.2) / UNIT),
    goal_shape="cube", goal_size=(0.6, 1.0), obstacle_shape="sphere", obstacle_size=(0.5, 1.0),
    edge_gap=0.5, start_lower=tuple(c / UNIT for c in START_EE), start_upper=tuple(c / UNIT for c in START_EE),
    start_gap=0.0)


def urdf_path() -> str:
    """pybullet_data's ``franka_panda/panda.urdf``."""
    try:
        import pybullet_data
    except ImportError as exc:
        raise ImportError(INSTALL) from exc
    return f"{pybullet_data.getDataPath()}/franka_panda/panda.urdf"


@functools.cache
def chain(dtype: torch.dtype = torch.float32, device: str = "cpu"):
    """The serial chain base -> ``panda_grasptarget`` (pytorch-kinematics), one per dtype."""
    try:
        import pytorch_kinematics as pk
    except ImportError as exc:
        raise ImportError(INSTALL) from exc
    with open(urdf_path(), "rb") as f:
        data = f.read()
    with contextlib.redirect_stderr(io.StringIO()):  # unknown URDF tags (material, contact)
        return pk.build_serial_chain_from_urdf(data, EE).to(dtype=dtype, device=device)


@functools.cache
def _steps(dtype: torch.dtype, device: str) -> tuple[tuple[Tensor, bool, bool], ...]:
    """The chain read by pytorch-kinematics, frame by frame from the base: (static offset
    (4, 4) = link offset @ joint offset, revolute?, in ``FRAMES``?)."""
    c = chain(dtype, device)
    eye = torch.eye(4, dtype=dtype, device=device)
    steps = []
    for name in c.get_frame_names(exclude_fixed=False)[1:]:
        frame = c.find_frame(name)
        static = eye
        for offset in (frame.link.offset, frame.joint.offset):
            static = static if offset is None else static @ offset.get_matrix()[0]
        revolute = frame.joint.joint_type == "revolute"
        if revolute and not torch.allclose(frame.joint.axis, eye[2, :3]):
            raise ValueError(f"{name}: FK here assumes revolute joints about z, got {frame.joint.axis}")
        steps.append((static, revolute, name in FRAMES))
    return tuple(steps)


def frame_positions(q: Tensor) -> Tensor:
    """World positions (m) of ``FRAMES``: q (..., 7) -> (..., 6, 3), differentiable.

    The chain's transforms (from pytorch-kinematics) are composed here as (N, 3, 4) poses:
    a revolute joint about z only mixes two rotation columns, which is several times
    faster than general 4x4 products (``forward_kinematics_tensor``; a test compares both
    with pybullet)."""
    flat = q.reshape(-1, 7)
    pose = torch.eye(4, dtype=q.dtype, device=q.device)[:3].expand(len(flat), 3, 4)
    cos, sin = torch.cos(flat), torch.sin(flat)
    out, joint = [], 0
    for static, revolute, wanted in _steps(q.dtype, str(q.device)):
        pose = pose @ static
        if revolute:
            c, s = cos[:, joint, None], sin[:, joint, None]
            x, y = pose[..., 0], pose[..., 1]
            pose = torch.stack([c * x + s * y, c * y - s * x, pose[..., 2], pose[..., 3]], -1)
            joint += 1
        if wanted:
            out.append(pose[..., 3])
    pos = torch.stack(out, 1) + q.new_tensor(BASE)
    return pos.reshape(*q.shape[:-1], len(FRAMES), 3)


def pk_frame_positions(q: Tensor) -> Tensor:
    """The same by pytorch-kinematics' own ``forward_kinematics_tensor``: (..., 7) -> (..., 6, 3)."""
    c = chain(q.dtype, str(q.device))
    index = torch.tensor([c.frame_to_idx[name] for name in FRAMES], device=q.device)
    transforms = c.forward_kinematics_tensor(q.reshape(-1, 7))  # (frames, N, 4, 4)
    pos = transforms[index, :, :3, 3].transpose(0, 1) + q.new_tensor(BASE)
    return pos.reshape(*q.shape[:-1], len(FRAMES), 3)


_MEMO: list = []  # [(weakref to q, q._version, grad mode, frame positions of q)]


def remember(q: Tensor, frames: Tensor) -> Tensor:
    """Keep ``frames`` = :func:`frame_positions` (q) for :func:`recall` while ``q`` lives."""
    _MEMO[:] = [(weakref.ref(q, _forget), q._version, torch.is_grad_enabled(), frames)]
    return frames


def recall(q: Tensor) -> Tensor:
    """:func:`frame_positions` (q), reused if ``positions`` just computed it for this same,
    unchanged tensor: the solver reads positions and penalty of each rollout, and FK is its
    main cost. Only the penalties recall; ``positions`` always computes afresh."""
    if _MEMO:
        q_ref, version, grad, frames = _MEMO[0]
        if q_ref() is q and version == q._version and grad == torch.is_grad_enabled():
            return frames
    return remember(q, frame_positions(q))


def _forget(ref: weakref.ref) -> None:
    if _MEMO and _MEMO[0][0] is ref:
        _MEMO.clear()


def body_points(frames: Tensor) -> tuple[Tensor, Tensor]:
    """Origins of the first F of ``FRAMES`` and the midpoints between neighbours:
    (..., F, 3) -> points (..., 2F - 1, 3) and their radii (2F - 1,), in metres."""
    mid = (frames[..., 1:, :] + frames[..., :-1, :]) / 2
    radius = frames.new_tensor(FRAME_RADIUS[: frames.shape[-2]])
    return torch.cat([frames, mid], -2), torch.cat([radius, (radius[1:] + radius[:-1]) / 2])


@functools.lru_cache(maxsize=4096)
def obstacle_spheres(formula: Formula) -> tuple[tuple[float, float, float, float], ...]:
    """Spheres that appear only negated in ``formula``, (x, y, z, r) in metres."""
    return tuple((a.x * UNIT, a.y * UNIT, a.z * UNIT, a.r * UNIT)
                 for a, negative in atom_polarity(formula).items() if negative and isinstance(a, Sphere))


@register
@dataclass(frozen=True)
class PandaEnv(Env):
    name: ClassVar[str] = "panda"
    state_dim: ClassVar[int] = 7
    control_dim: ClassVar[int] = 7
    # The paper's Panda iterations (REFERENCE.md): Grad-lite 50, Grad 150, CEM 200.
    method_defaults: ClassVar[dict[str, dict]] = {
        "grad_lite": {"iterations": 50}, "grad": {"iterations": 150}, "cem": {"iterations": 200}}
    # Demonstrations: 4 starts x 4 inits, early stop at robustness 0.1, initial controls a smooth
    # curve through 8 draws of std 1 (bench/bench_panda.py: solved specs/s 3.9x the generic 8 x 8's,
    # partial order 10 of 16 solved against 2 with the small default init, demos as smooth).
    solver_defaults: ClassVar[dict] = {"starts": 4, "inits": 4, "stop_rho": 0.1, "init_scale": 1.0, "init_knots": 8}
    dt: float = 0.05
    horizon: int = 64
    control_limit: tuple[float, ...] = (1.0,) * 7  # rad/s
    start_noise: float = 0.05  # x0 = Q_START + U(-noise, noise) per joint (rad)
    limit_weight: float = 10.0  # penalty per rad beyond the buffered limits
    table_weight: float = 10.0  # penalty per STL unit of a body point below its clearance
    sphere_weight: float = 10.0  # penalty per STL unit of a body point inside a sphere
    scene: SceneConfig = SCENE

    # -- dynamics
    def integrate(self, x0: Tensor, u: Tensor) -> Tensor:
        """Euler steps clamped to the joint limits: x0 (B, 7), u (B, T, 7) -> (B, T + 1, 7)."""
        lower, upper = x0.new_tensor(Q_LOWER), x0.new_tensor(Q_UPPER)
        q = torch.clamp(x0, lower, upper)
        states = [q]
        for t in range(u.shape[1]):
            q = torch.clamp(q + u[:, t] * self.dt, lower, upper)
            states.append(q)
        return torch.stack(states, 1)

    def positions(self, states: Tensor) -> Tensor:
        """End-effector positions in STL units: (..., T + 1, 7) -> (..., T + 1, 3)."""
        return remember(states, frame_positions(states))[..., -1, :] / UNIT

    # -- solver terms and the demonstration filter
    def body_penalty(self, states: Tensor) -> Tensor:
        """Joint limits (buffered) and table clearance of the body points: (B, T + 1, 7) -> (B,)."""
        lower, upper = states.new_tensor(Q_LOWER) + LIMIT_BUFFER, states.new_tensor(Q_UPPER) - LIMIT_BUFFER
        limits = (torch.relu(states - upper) + torch.relu(lower - states)).sum(-1).mean(-1)
        points, radius = body_points(recall(states))
        below = torch.relu(TABLE_TOP + radius + SAFETY - points[..., 2]) / UNIT
        return self.limit_weight * limits + self.table_weight * below.sum(-1).mean(-1)

    def penalty(self, formulas: list[Formula], states: Tensor, controls: Tensor) -> Tensor:
        """:meth:`body_penalty` plus the penetration of the body points (end-effector aside:
        the formula covers it) into row i's obstacle spheres (``formulas[i]``): (B, T + 1, 7),
        (B, T, 7) -> (B,)."""
        out = self.body_penalty(states)
        spheres = [obstacle_spheres(f) for f in formulas]
        count = max(map(len, spheres), default=0)
        if count == 0:
            return out
        pad = [s + ((1e3, 1e3, 1e3, 0.0),) * (count - len(s)) for s in spheres]  # far, empty
        balls = states.new_tensor(pad)  # (B, K, 4)
        points, radius = body_points(recall(states)[..., :-1, :])  # no EE
        B, L, n = points.shape[:3]
        flat, centers = points.reshape(B, L * n, 3), balls[..., :3]
        square = (flat.square().sum(-1, keepdim=True) - 2 * flat @ centers.transpose(1, 2)
                  + centers.square().sum(-1)[:, None])  # (B, L n, K): one product, not a norm
        gap = square.clamp_min(1e-12).sqrt().view(B, L, n, -1)
        inside = torch.relu(balls[:, None, None, :, 3] + radius[:, None] + SAFETY - gap) / UNIT
        return out + self.sphere_weight * inside.sum((-2, -1)).mean(-1)

    def feasible(self, states: Tensor, controls: Tensor) -> Tensor:
        """Joints within their limits and every body point clear of the table top:
        (B, T + 1, 7), (B, T, 7) -> (B,) bool."""
        lower, upper = states.new_tensor(Q_LOWER), states.new_tensor(Q_UPPER)
        within = ((states >= lower - 1e-6) & (states <= upper + 1e-6)).flatten(1).all(-1)
        points, radius = body_points(frame_positions(states))
        clear = (points[..., 2] - radius >= TABLE_TOP).flatten(1).all(-1)
        return within & clear

    # -- tasks
    def start_state(self, position: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The paper's start configuration with uniform noise; ``position`` is not used."""
        q = np.asarray(Q_START) + rng.uniform(-self.start_noise, self.start_noise, 7)
        return np.clip(q, Q_LOWER, Q_UPPER)

    def sample_task(self, template: str, rng: np.random.Generator) -> Task:
        check_template(template)
        s = self.scene
        n_goals = 1 if template == "single" else int(rng.choice(s.goal_counts))
        n_obstacles = int(rng.choice(s.obstacle_counts, p=s.obstacle_probs))
        goals, obstacles = self.place(n_goals, n_obstacles, rng)
        formula = build_formula(template, goals, obstacles, s, rng)
        return Task(formula, template, self.start_state(None, rng))

    def place(self, n_goals: int, n_obstacles: int, rng: np.random.Generator) -> tuple[list[Atom], list[Atom]]:
        """Goal cubes resting on the table, obstacle spheres on it (half) or in mid-air, all
        within reach, ``scene.edge_gap`` apart and clear of the start pose."""
        placed: list[tuple[np.ndarray, float]] = []
        goals = [self._place("goal", placed, rng) for _ in range(n_goals)]
        if any(g is None for g in goals):
            raise RuntimeError(f"could not place {n_goals} goal cubes in {self.scene.max_tries} tries each")
        obstacles = [self._place("obstacle", placed, rng) for _ in range(n_obstacles)]
        return goals, [o for o in obstacles if o is not None]

    def _place(self, role: str, placed: list, rng: np.random.Generator) -> Atom | None:
        s = self.scene
        for _ in range(s.max_tries):
            size = round(float(rng.uniform(*getattr(s, f"{role}_size"))), 4)  # STL units
            x, y = rng.uniform(*TABLE_XY)
            if not REACH[0] <= math.hypot(x, y) <= REACH[1]:
                continue
            lift = size / 2 if role == "goal" else size + (AIR * rng.random() / UNIT if rng.random() < 0.5 else 0.0)
            center = np.array([x / UNIT, y / UNIT, TABLE_TOP / UNIT + lift]).round(4)
            atom = (Cube if role == "goal" else Sphere)(*center, size)
            if _gap(center, atom.bounding_radius, placed) >= s.edge_gap and _clear_of_start(center, atom.bounding_radius):
                placed.append((center, atom.bounding_radius))
                return atom
        return None

    # -- drawing
    def draw(self, ax, formula: Formula, trajectories=None, x0=None, title: str | None = None):
        """A pybullet rendering: table, goal cubes (green), obstacle spheres (red), the first
        trajectory's arm at a few steps and every end-effector path. trajectories:
        (k, T + 1, 7) joint states; x0 (7,): the arm drawn when there are none."""
        from envs.panda_scene import draw

        draw(ax, formula, trajectories, x0, title)


def _gap(center: np.ndarray, radius: float, placed: list[tuple[np.ndarray, float]]) -> float:
    """Smallest free distance from a ball to the placed ones (STL units, +inf if none)."""
    return min((float(np.linalg.norm(center - c)) - radius - r for c, r in placed), default=np.inf)


@functools.lru_cache(maxsize=1)
def _start_points() -> tuple[np.ndarray, np.ndarray]:
    """Body points (11, 3) and radii (11,) of the start pose, in STL units."""
    with torch.no_grad():
        points, radius = body_points(frame_positions(torch.tensor(Q_START, dtype=torch.float64)))
    return points.numpy() / UNIT, radius.numpy() / UNIT


def _clear_of_start(center: np.ndarray, radius: float) -> bool:
    points, radii = _start_points()
    return bool((np.linalg.norm(points - center, axis=-1) - radii - radius >= START_GAP / UNIT).all())
