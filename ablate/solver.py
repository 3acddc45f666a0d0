"""Gradient-based trajectory optimisation for STL tasks (demonstrations, Grad / Grad-lite).

For each task: several start states (the task's own first) x several control
initialisations, optimised together by Adam on the paper's loss (appendix A.1)::

    relu(margin - rho_smooth) + control_cost * mean(u^2) + env.penalty(formulas, states, u)

Controls are ``limit * tanh(z)``, so every rollout is within the control limits by
construction (the paper's ``relu(u^2 - 1)`` penalty is then always 0 and left out). Many tasks
are solved in one call: their rollouts are one batch, and each task's loss depends on its own
parameters only, so a task's result does not depend on which other tasks share its batch.

Device: :func:`solve` draws its start states and initialisations on the CPU (numpy, one
stream per task, so they are the same on every device), moves them to ``device`` once, and
from there every tensor of the optimisation and the scoring is made on that device (from its
inputs: ``new_tensor``, ``device=``); its :class:`~envs.base.Solution` stays there (the caller
moves it to the CPU to write it). The only transfers in the loop are the early-stop decisions
(a few booleans every ``check_every`` iterations, which pick the tasks still running). CUDA
float32 rounds differently from the CPU, so solutions made on a GPU are as good but not
bit-identical to the CPU's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from ablate.stl import Atom, batch_robustness, finite_or_lowest
from ablate.stl.templates import sample_start
from envs.base import Env, Solution, Task


@dataclass(frozen=True)
class SolverConfig:
    starts: int = 8  # start states per task, the task's own first
    inits: int = 8  # control initialisations per start state
    iterations: int = 150
    lr: float = 0.1
    tau: float = 20.0  # smooth robustness temperature
    margin: float = 0.5
    control_cost: float = 0.01
    init_scale: float = 0.1  # std of the initial tanh pre-activations (small: smooth demos)
    # 0: an independent draw per step; k >= 1: a piecewise-linear curve through k draws spread
    # over the horizon (large init_scale stays smooth: candidates start on distinct paths)
    init_knots: int = 0
    # Early stop: a task stops once this many of its start states reach exact robustness
    # >= stop_rho (checked every check_every iterations); 0 runs every task to the end.
    stop_starts: int = 0
    stop_rho: float = 0.25
    check_every: int = 10

    def __post_init__(self) -> None:
        if self.check_every < 1:
            raise ValueError(f"check_every must be >= 1, got {self.check_every}")


def stop_at(stop_rho: float | None, check_every: int) -> dict:
    """The :class:`SolverConfig` fields of "stop once any one candidate reaches exact
    robustness ``stop_rho``", checked every ``check_every`` iterations (``{}``: no stop)."""
    if stop_rho is None:
        return {}
    return {"stop_starts": 1, "stop_rho": float(stop_rho), "check_every": int(check_every)}


DEVICES = ("auto", "cpu", "cuda")


class DeviceError(ValueError):
    """A device setting this machine cannot honour (``cuda`` without CUDA), or an unknown one."""


def resolve_device(setting: str, key: str = "device") -> torch.device:
    """``auto`` (CUDA where torch sees a CUDA device, else the CPU), ``cpu`` or ``cuda``; ``cuda``
    on a machine without CUDA is refused, in one line naming ``key``."""
    setting = str(setting)
    if setting not in DEVICES:
        raise DeviceError(f"{key}={setting}: must be one of {', '.join(DEVICES)}")
    if setting == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if setting == "cuda" and not torch.cuda.is_available():
        why = "this torch is a CPU build" if torch.version.cuda is None else "torch sees no CUDA device"
        raise DeviceError(f"{key}=cuda: CUDA is not available on this machine ({why}); "
                          f"use {key}=cpu or {key}=auto")
    return torch.device(setting)


def start_states(env: Env, task: Task, count: int, rng: np.random.Generator) -> np.ndarray:
    """The task's x0 and ``count - 1`` more start states clear of its objects: (count, n)."""
    atoms = list(dict.fromkeys(n for n in task.formula.walk() if isinstance(n, Atom)))
    extra = [env.start_state(sample_start(atoms, env.scene, rng), rng) for _ in range(count - 1)]
    return np.stack([task.x0, *extra])


def initial_controls(rng: np.random.Generator, shape: tuple[int, int, int], config: SolverConfig) -> np.ndarray:
    """Initial tanh pre-activations (P, T, m): N(0, init_scale) at each step, or with
    ``init_knots`` = k >= 1 linear between k such draws at evenly spread steps (the first at
    step 0, the last at T - 1)."""
    if config.init_knots == 0:
        return rng.normal(0.0, config.init_scale, shape)
    count, horizon, dim = shape
    knots = rng.normal(0.0, config.init_scale, (count, config.init_knots, dim))
    at = np.linspace(0.0, config.init_knots - 1, horizon)  # each step's place between the knots
    lo = np.floor(at).astype(int)
    hi = np.minimum(lo + 1, config.init_knots - 1)
    w = (at - lo)[None, :, None]
    return knots[:, lo] * (1.0 - w) + knots[:, hi] * w


def solve(
    env: Env, tasks: list[Task], rngs: list[np.random.Generator], config: SolverConfig = SolverConfig(),
    device: torch.device | str = "cpu",
) -> Solution:
    """Optimise controls for every task at once on ``device``; ``rngs[i]`` draws task i's starts
    and inits (on the CPU, the same draws whatever the device). The solution is on ``device``."""
    K, P, T = config.starts, config.starts * config.inits, env.horizon
    x0 = np.stack([start_states(env, t, K, r) for t, r in zip(tasks, rngs)])  # (S, K, n)
    z0 = np.stack([initial_controls(r, (P, T, env.control_dim), config) for r in rngs])
    # rounded to float32 on the CPU, then moved: the same float32 numbers on every device
    x0_all = torch.as_tensor(np.repeat(x0, config.inits, axis=1), dtype=torch.float32).to(device)
    formulas = [t.formula for t in tasks]
    z = optimize(env, formulas, x0_all, torch.as_tensor(z0, dtype=torch.float32).to(device), config)
    controls = env.squash(z).double()  # float32 values, exactly representable
    return best_per_start(env, formulas, x0_all.double(), controls, config)


def optimize(env: Env, formulas: list, x0_all: Tensor, z0: Tensor, config: SolverConfig,
             iterations: int | None = None) -> Tensor:
    """Adam on the solver's loss for S tasks at once, P candidates each.

    formulas: S; x0_all: (S, P, n); z0: (S, P, T, m) initial tanh pre-activations ->
    final pre-activations (S, P, T, m), detached (a task stopped early keeps the parameters
    it stopped with). ``iterations`` defaults to ``config.iterations``. Runs where ``z0`` is;
    ``x0_all`` must be there too."""
    return optimize_counted(env, formulas, x0_all, z0, config, iterations)[0]


def optimize_counted(env: Env, formulas: list, x0_all: Tensor, z0: Tensor, config: SolverConfig,
                     iterations: int | None = None) -> tuple[Tensor, Tensor]:
    """:func:`optimize`, also returning how many Adam steps each task ran: (S,) int64
    (fewer than the limit for a task that stopped early), on the CPU."""
    S, P, T = z0.shape[0], z0.shape[1], z0.shape[2]
    if x0_all.device != z0.device:
        raise ValueError(f"optimize: x0_all is on {x0_all.device}, z0 on {z0.device}; put both on one device")
    z = z0.clone().requires_grad_(True)
    final = z0.clone()
    active = torch.arange(S)  # on the CPU: it picks the formulas (Python objects)
    rows_on = active.to(z0.device)  # the same indices where the tensors are
    steps = torch.zeros(S, dtype=torch.int64)  # filled in as tasks stop, and at the end
    done = 0  # Adam steps taken so far by every task still active
    optimizer = torch.optim.Adam([z], lr=config.lr)
    for it in range(config.iterations if iterations is None else iterations):
        active_formulas = [formulas[i] for i in active.tolist()]
        u = env.squash(z[rows_on])
        states = env.rollout(x0_all[rows_on].flatten(0, 1), u.flatten(0, 1))
        pos = env.positions(states).view(len(active), P, T + 1, -1)
        rho = batch_robustness(active_formulas, pos, tau=config.tau)  # (S_active, P)
        rows = [f for f in active_formulas for _ in range(P)]  # each rollout's formula
        loss = (torch.relu(config.margin - rho).sum() + config.control_cost * u.square().mean((2, 3)).sum()
                + env.penalty(rows, states, u.flatten(0, 1)).sum())
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        done = it + 1
        if config.stop_starts and done % config.check_every == 0:
            # the one transfer to the host in the loop: which tasks stop (S_active booleans)
            finished = _finished(env, active_formulas, x0_all[rows_on], z[rows_on].detach(), config).cpu()
            stopped = active[finished].to(z0.device)
            final[stopped] = z[stopped].detach()
            steps[active[finished]] = done
            active = active[~finished]
            rows_on = active.to(z0.device)
            if len(active) == 0:
                break
    final[rows_on] = z[rows_on].detach()
    steps[active] = done
    return final, steps


def _finished(env: Env, formulas, x0_all: Tensor, z: Tensor, config: SolverConfig) -> Tensor:
    """(S,) bool: tasks with at least ``stop_starts`` starts at exact robustness >= stop_rho."""
    S, P, T, _ = z.shape
    with torch.no_grad():
        states = env.rollout(x0_all.flatten(0, 1), env.squash(z).flatten(0, 1))
        rho = batch_robustness(formulas, env.positions(states).view(S, P, T + 1, -1))
    best = torch.where(rho.isnan(), -torch.inf, rho).view(S, config.starts, config.inits).amax(-1)  # NaN: not done
    return (best >= config.stop_rho).sum(-1) >= config.stop_starts


def best_per_start(env: Env, formulas, x0_all: Tensor, controls: Tensor, config: SolverConfig) -> Solution:
    """Exact float64 scoring of every rollout; keep the best initialisation per start state."""
    S, P, T, _ = controls.shape
    K = config.starts
    with torch.no_grad():
        states = env.rollout(x0_all.flatten(0, 1), controls.flatten(0, 1)).view(S, P, T + 1, -1)
        rho = batch_robustness(formulas, env.positions(states)).view(S, K, config.inits)
        best = finite_or_lowest(rho).argmax(-1)  # (S, K); NaN never picked over a real score
        pick = (best + torch.arange(K, device=best.device) * config.inits).view(S, K)
        task = torch.arange(S, device=best.device)[:, None]

        def take(x: Tensor) -> Tensor:  # x[i, pick[i]] for every task i, in one gather
            return x[task, pick]

        return Solution(
            x0=take(x0_all), controls=take(controls), states=take(states),
            robustness=rho.gather(-1, best[..., None])[..., 0],
        )
