"""The Panda scene in pybullet (DIRECT mode, nothing on screen) and its headless rendering.

Plane, ``table/table.urdf`` at [0.4, 0, 0] turned by pi/2 about z, the arm at ``BASE``
(paper appendix A.1); goal cubes and obstacle spheres are visual-only bodies added per image.
Images come from pybullet's CPU renderer (``ER_TINY_RENDERER``); end-effector paths are
projected with the same camera and drawn by matplotlib on top.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import torch

from ablate.stl.polarity import atom_polarity
from envs.panda import BASE, INSTALL, Q_START, UNIT, frame_positions, urdf_path

ARMS = 4  # arm bodies in the scene: the first trajectory at this many steps
SIZE = (320, 320)  # image width, height (pixels)
EYE, TARGET = (1.75, -1.3, 1.6), (0.35, -0.1, 0.75)  # camera (m)
GOAL_RGBA, OBSTACLE_RGBA = (0.1, 0.75, 0.2, 1.0), (0.9, 0.15, 0.1, 1.0)


def _pybullet():
    try:
        import pybullet
        import pybullet_data
    except ImportError as exc:
        raise ImportError(INSTALL) from exc
    return pybullet, pybullet_data


@functools.lru_cache(maxsize=1)
def scene() -> tuple[int, tuple[int, ...]]:
    """A DIRECT-mode client with plane, table and ``ARMS`` arms: (client, arm body ids)."""
    p, data = _pybullet()
    client = p.connect(p.DIRECT)
    p.setAdditionalSearchPath(data.getDataPath(), physicsClientId=client)
    p.loadURDF("plane.urdf", physicsClientId=client)
    p.loadURDF("table/table.urdf", [0.4, 0.0, 0.0], p.getQuaternionFromEuler([0, 0, math.pi / 2]),
               useFixedBase=True, physicsClientId=client)
    arms = tuple(p.loadURDF(urdf_path(), BASE, useFixedBase=True, physicsClientId=client) for _ in range(ARMS))
    for k, arm in enumerate(arms[1:], 1):  # earlier steps lighter
        shade = 0.85 - 0.5 * k / (ARMS - 1)
        for link in range(-1, p.getNumJoints(arm, physicsClientId=client)):
            p.changeVisualShape(arm, link, rgbaColor=(shade, shade, shade + 0.1, 1.0), physicsClientId=client)
    return client, arms


def camera() -> tuple[tuple, tuple]:
    """The view and projection matrices (column-major, as pybullet returns them)."""
    p, _ = _pybullet()
    view = p.computeViewMatrix(EYE, TARGET, (0, 0, 1))
    proj = p.computeProjectionMatrixFOV(fov=56, aspect=SIZE[0] / SIZE[1], nearVal=0.05, farVal=6.0)
    return view, proj


def project(points: np.ndarray) -> np.ndarray:
    """World points (..., 3) in metres -> pixel coordinates (..., 2) of :func:`render`."""
    view, proj = camera()
    m = np.asarray(proj).reshape(4, 4).T @ np.asarray(view).reshape(4, 4).T
    h = np.concatenate([points, np.ones((*points.shape[:-1], 1))], -1) @ m.T
    ndc = h[..., :2] / h[..., 3:4]
    return np.stack([(ndc[..., 0] + 1) / 2 * SIZE[0], (1 - ndc[..., 1]) / 2 * SIZE[1]], -1)


def render(formula, arms: np.ndarray) -> np.ndarray:
    """An RGB image (H, W, 3) uint8 of the scene, ``formula``'s objects (goals green,
    obstacles red) and the arm at each joint configuration of ``arms`` (k <= ARMS, 7);
    unused arms are moved under the floor."""
    p, _ = _pybullet()
    client, bodies = scene()
    objects = []
    for atom, negative in atom_polarity(formula).items():
        center = [c * UNIT for c in atom.center]
        rgba = OBSTACLE_RGBA if negative else GOAL_RGBA
        if atom.kind == "sphere":
            shape = p.createVisualShape(p.GEOM_SPHERE, radius=atom.r * UNIT, rgbaColor=rgba, physicsClientId=client)
        else:
            half = [atom.side * UNIT / 2] * 3
            shape = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=client)
        objects.append(p.createMultiBody(0, -1, shape, center, physicsClientId=client))
    try:
        for k, arm in enumerate(bodies):
            below = k >= len(arms)
            p.resetBasePositionAndOrientation(arm, (0, 0, -5.0) if below else BASE, (0, 0, 0, 1), physicsClientId=client)
            for j, angle in enumerate(arms[k] if not below else Q_START):
                p.resetJointState(arm, j, float(angle), physicsClientId=client)
        view, proj = camera()
        _, _, rgba, _, _ = p.getCameraImage(*SIZE, view, proj, renderer=p.ER_TINY_RENDERER,
                                            physicsClientId=client)
    finally:
        for body in objects:
            p.removeBody(body, physicsClientId=client)
    return np.reshape(np.asarray(rgba, dtype=np.uint8), (SIZE[1], SIZE[0], 4))[..., :3]


def draw(ax, formula, trajectories=None, x0=None, title: str | None = None) -> None:
    """:meth:`envs.panda.PandaEnv.draw`: the rendering, with the end-effector paths of
    ``trajectories`` (k, T + 1, 7) as lines (starts as dots) and the arm of the first at
    ``ARMS`` evenly spaced steps (or at ``x0``, else the start pose, when there is none)."""
    if trajectories is not None:
        states = torch.as_tensor(trajectories).detach().cpu().double()
        states = states.reshape(-1, *states.shape[-2:])
        steps = np.linspace(0, states.shape[1] - 1, ARMS).round().astype(int)
        arms = states[0, steps].numpy()
    else:
        states = None
        arms = np.asarray([x0 if x0 is not None else Q_START], dtype=np.float64)
    ax.imshow(render(formula, arms))
    if states is not None:
        with torch.no_grad():
            paths = project(frame_positions(states)[..., -1, :].numpy())
        for path in paths:
            (line,) = ax.plot(path[:, 0], path[:, 1], lw=1.2, alpha=0.9)
            ax.plot(path[0, 0], path[0, 1], "o", color=line.get_color(), ms=3)
    ax.set_xlim(0, SIZE[0])
    ax.set_ylim(SIZE[1], 0)
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=7)
