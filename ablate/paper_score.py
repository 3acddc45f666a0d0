"""The paper's score, recorded beside ours: the reference code's success test for one formula.

The reference (mengyuest/TeLoGraF, ``train_gstl_v1.py``) keeps the best of its K samples by its
smooth robustness (:func:`ablate.stl.reference.reference_robustness`) of the model's
**predicted** states, never executed, and counts a success where that best is > 0. Its
temperature is per env (``REFERENCE_TAU``: 10 Linear/Dubins, 5000 mazes, 500 Panda), it uses
``Until1`` on the mazes only, and it scores the original formula (OOD copies and shuffled
operands only change what the encoder reads). Its trajectories hold the rows
``(x_t, u_t)``, t < T, so the last predicted state ``x_T`` is not scored.

Units and regions are the reference's: maze goals are disks of radius 1 in the simulator's
world units (``generate_maze_scene.py``: ``cell_to_object``; cells are ``sim_scaling`` world
units wide), Panda's lengths are metres (a cube goal is the ball of its half side; the
reference's 0.1 m end-effector offset and its gripper-vertical predicate are not reproduced).
"""

from __future__ import annotations

import torch
from torch import Tensor

from ablate.stl.formula import Atom, Box, Circle, Cube, Formula, Sphere
from ablate.stl.reference import reference_robustness

REFERENCE_TAU = {"linear": 10.0, "dubins": 10.0, "pointmaze": 5000.0, "antmaze": 5000.0, "panda": 500.0}
UNTIL1_ENVS = ("pointmaze", "antmaze")  # train_gstl_v1.py: use_until1
MAZE_GOAL_RADIUS = 1.0  # world units


def reference_env(env) -> str | None:
    """The reference env ``env`` is, or derives from (its class or a base class registered
    under a name of ``REFERENCE_TAU``), else None."""
    for cls in type(env).__mro__:
        name = cls.__dict__.get("name")
        if isinstance(name, str) and name in REFERENCE_TAU:
            return name
    return None


def reference_tau(env, tau: float | None = None) -> float | None:
    """``tau`` where given (``eval.paper_tau``), else the reference's for ``env`` (an env or its
    name); None for an env the reference does not have (no paper score is recorded there)."""
    if tau is not None:
        return float(tau)
    return REFERENCE_TAU.get(env if isinstance(env, str) else reference_env(env))


def world_scale(env) -> float:
    """Reference length units per formula unit: the maze cell width, 0.1 m per Panda unit, else 1."""
    if reference_env(env) == "panda":
        from envs.panda import UNIT

        return UNIT
    return float(getattr(env, "sim_scaling", 1.0))


def reference_region(atom: Atom, scale: float, maze: bool) -> Atom:
    """``atom`` as the reference draws it, in its units: a maze cell (a box) is a disk of radius
    ``MAZE_GOAL_RADIUS``; a cube the ball of its half side; circles and spheres keep their size."""
    center = [c * scale for c in atom.center]
    if isinstance(atom, Box):
        return Circle(*center, MAZE_GOAL_RADIUS if maze else atom.side / 2 * scale)
    if isinstance(atom, Cube):
        return Sphere(*center, atom.side / 2 * scale)
    return type(atom)(*center, atom.size * scale)


def reference_formula(formula: Formula, scale: float, maze: bool) -> Formula:
    """``formula`` with every atom replaced by :func:`reference_region`."""
    if isinstance(formula, Atom):
        return reference_region(formula, scale, maze)
    children = tuple(reference_formula(c, scale, maze) for c in formula.children)
    return formula.with_children(children) if children else formula


def paper_scores(formula: Formula, env, predicted: Tensor, tau: float) -> Tensor:
    """The reference's robustness of each of K plans: predicted states (K, T+1, n) -> (K,)."""
    scale = world_scale(env)
    maze = reference_env(env) in UNTIL1_ENVS
    positions = env.positions(predicted)[:, :-1].float() * scale  # rows x_0 .. x_{T-1}
    with torch.no_grad():
        return reference_robustness(reference_formula(formula, scale, maze), positions, tau, until1=maze)
