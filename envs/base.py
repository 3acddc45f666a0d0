"""The environment interface: batched differentiable dynamics, positions, tasks, drawing.

Trajectories are ``T + 1`` states ``x_0 .. x_T`` driven by ``T`` controls ``u_0 .. u_{T-1}``
(T = ``horizon``); STL is scored on the positions of all ``T + 1`` states.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import torch
from torch import Tensor

from ablate.registry import Registry
from ablate.stl import Formula
from ablate.stl.polarity import atom_polarity
from ablate.stl.templates import SceneConfig, sample_template

ENVS: Registry[type["Env"]] = Registry("env")
"""Every environment, by ``name``; ``ENVS[name]`` of an unknown name lists the choices."""

register = ENVS.register
"""Class decorator: add an environment to the registry under ``cls.name``; a name another
environment has is refused."""

make = ENVS.make
"""``make(name, **overrides)``: the environment registered as ``name``; an unknown name lists
the choices."""


@dataclass
class Solution:
    """Best trajectory per start state of each of S tasks (K = ``starts``).

    x0: (S, K, n); controls: (S, K, T, m); states: (S, K, T + 1, n); robustness: (S, K),
    exact, of the rollout of ``controls`` in float64."""

    x0: Tensor
    controls: Tensor
    states: Tensor
    robustness: Tensor


@dataclass(frozen=True)
class Task:
    """One planning problem: reach/avoid specification, template and initial state (n,)."""

    formula: Formula
    template: str
    x0: np.ndarray = field(compare=False)


@dataclass(frozen=True)
class Env:
    """Base class. Subclasses set the class constants and implement ``step_all``."""

    name: ClassVar[str]
    state_dim: ClassVar[int]
    control_dim: ClassVar[int]
    # True: the dynamics live in a simulator (mazes), so ``rollout`` is not a torch model;
    # plans are scored on their predicted states and run through ``execute``.
    simulated: ClassVar[bool] = False
    # Per-method default settings for this env, e.g. {"grad": {"iterations": 150}}.
    method_defaults: ClassVar[dict[str, dict]] = {}
    # Demonstration solver settings for this env (``ablate data``), e.g. {"starts": 4}.
    solver_defaults: ClassVar[dict] = {}
    dt: float = 0.5
    horizon: int = 64
    control_limit: tuple[float, ...] = (1.0, 1.0)
    scene: SceneConfig = SceneConfig()

    # -- dynamics
    def clip_controls(self, u: Tensor) -> Tensor:
        """Controls clamped to ``|u_i| <= control_limit[i]``: (..., m)."""
        limit = u.new_tensor(self.control_limit)
        return torch.maximum(torch.minimum(u, limit), -limit)

    def squash(self, z: Tensor) -> Tensor:
        """Unconstrained parameters to controls within the limits (tanh): (..., m)."""
        return torch.tanh(z) * z.new_tensor(self.control_limit)

    def rollout(self, x0: Tensor, u: Tensor) -> Tensor:
        """States from an initial state and controls, limits enforced by clamping.

        x0: (B, n), u: (B, T, m) -> states (B, T + 1, n), states[:, 0] = x0."""
        if x0.shape[-1] != self.state_dim or u.shape[-1] != self.control_dim:
            raise ValueError(
                f"{self.name}: x0 (B, {self.state_dim}) and u (B, T, {self.control_dim}) "
                f"expected, got {tuple(x0.shape)} and {tuple(u.shape)}"
            )
        return self.integrate(x0, self.clip_controls(u))

    def integrate(self, x0: Tensor, u: Tensor) -> Tensor:
        raise NotImplementedError

    def positions(self, states: Tensor) -> Tensor:
        """What the predicates read: (..., T + 1, n) -> (..., T + 1, 2)."""
        return states[..., :2]

    def states_from_positions(self, positions: Tensor) -> Tensor:
        """Full states of planned positions, for a planner that plans positions only
        (``model.states_only``): (B, T + 1, 2) -> (B, T + 1, n), differentiable. Default: the
        positions where they are the whole state (AntMaze's xy); an env with more state says how."""
        if self.state_dim != 2:
            raise ValueError(f"env {self.name!r} cannot complete its {self.state_dim}-number states from planned "
                             "positions (model.states_only=true)")
        return positions

    def penalty(self, formulas: list[Formula], states: Tensor, controls: Tensor) -> Tensor:
        """Solver loss beyond the STL term (joint limits, clearances, a robot's body kept off
        its obstacles): ``formulas[i]`` is row i's specification, states (B, T + 1, n),
        controls (B, T, m) -> (B,), differentiable. None by default."""
        return states.new_zeros(states.shape[0])

    def feasible(self, states: Tensor, controls: Tensor) -> Tensor:
        """Whether a trajectory may be kept as a demonstration besides satisfying its
        specification: (B, T + 1, n), (B, T, m) -> (B,) bool. All by default."""
        return torch.ones(states.shape[0], dtype=torch.bool, device=states.device)

    def execute(self, x0: Tensor, states: Tensor, controls: Tensor) -> Tensor:
        """Run one plan: x0 (n,), planned states (T + 1, n) and controls (T, m) -> executed
        states (T + 1, n). Default: the rollout of the controls; simulated envs track the
        planned positions with their own controller."""
        return self.rollout(x0[None], controls[None])[0]

    # -- tasks
    def start_state(self, position: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A full initial state (n,) at a start position (2,)."""
        return np.asarray(position, dtype=np.float64)

    def sample_task(self, template: str, rng: np.random.Generator) -> Task:
        s = sample_template(template, self.scene, rng)
        return Task(s.formula, template, self.start_state(s.start, rng))

    def demonstrate(self, tasks: list[Task], rngs: list[np.random.Generator], config, solve):
        """Demonstrations for a batch of tasks -> (tasks, a ``Solution``). Default: ``solve(env,
        tasks, rngs, config)``, the gradient solver handed in by the data generator
        (:func:`ablate.solver.solve`: envs do not import it, it imports them). Envs whose formulas
        are finished after the demonstration (mazes calibrate time windows) return the
        finished tasks."""
        return tasks, solve(self, tasks, rngs, config)

    # -- drawing
    def draw(self, ax, formula: Formula, trajectories=None, x0=None, title: str | None = None):
        """Goals (green), obstacles (red), paths with their starts (dots), ``x0`` (black).

        trajectories: (k, T + 1, n) states, array or tensor; x0: (n,)."""
        from matplotlib import patches

        for atom, negative_only in atom_polarity(formula).items():
            color = "tab:red" if negative_only else "tab:green"
            if atom.kind == "circle":
                shape = patches.Circle(atom.center, atom.r, color=color, alpha=0.35)
            else:
                half = atom.side / 2
                shape = patches.Rectangle(
                    (atom.x - half, atom.y - half), atom.side, atom.side, color=color, alpha=0.35
                )
            ax.add_patch(shape)
        draw_paths(ax, trajectories, x0, self.scene.lower, self.scene.upper, title)


def draw_paths(ax, trajectories, x0, lower, upper, title: str | None = None, lw: float = 1.2) -> None:
    """Paths (xy of each state) with their starts (dots), ``x0`` (black), the frame
    [lower, upper] with ticks at its bounds, and the title. trajectories: (k, T + 1, n) array
    or tensor, or None."""
    if trajectories is not None:
        paths = np.asarray(torch.as_tensor(trajectories).detach().cpu())[..., :2]
        for path in paths.reshape(-1, *paths.shape[-2:]):
            (line,) = ax.plot(path[:, 0], path[:, 1], lw=lw, alpha=0.9)
            ax.plot(path[0, 0], path[0, 1], "o", color=line.get_color(), ms=3)
    if x0 is not None:
        ax.plot(x0[0], x0[1], "ko", ms=4)
    ax.set_xlim(lower[0], upper[0])
    ax.set_ylim(lower[1], upper[1])
    ax.set_aspect("equal")
    ax.set_xticks([lower[0], upper[0]], [f"{lower[0]:g}", f"{upper[0]:g}"])  # the workspace's bounds
    ax.set_yticks([lower[1], upper[1]], [f"{lower[1]:g}", f"{upper[1]:g}"])
    ax.tick_params(labelsize=6, length=2, pad=1)
    if title:
        ax.set_title(title, fontsize=7)
