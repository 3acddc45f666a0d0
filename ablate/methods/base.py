"""The method interface and registry (see :mod:`ablate.methods`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

import torch
from torch import Tensor

from ablate.registry import Registry
from ablate.stl import Formula


@dataclass
class Plans:
    """K candidate plans for one task, world units: controls (K, T, m), the method's own
    predicted states (K, T+1, n) (for classical methods, the rollout of its controls), and
    the gradient steps on smooth robustness it took for them (Grad's, refinement's; None for
    a method that takes none)."""

    controls: Tensor
    predicted: Tensor
    solver_iterations: int | None = None


TRAINED = "learned"  # the name of the one method that plans with a trained run (Learned)


class Method:
    """Base class: subclasses set ``name`` and ``Config`` (a dataclass of settings) and
    implement :meth:`plan`."""

    name: ClassVar[str]
    device: torch.device = torch.device("cpu")
    needs_dynamics: ClassVar[bool] = False  # True: optimises through env.rollout (torch)

    @classmethod
    def base_defaults(cls):
        """The settings for any env (an instance of ``cls.Config``)."""
        return cls.Config()

    @classmethod
    def defaults(cls, env=None):
        """The default settings for ``env``: :meth:`base_defaults` with the env's own
        (``env.method_defaults[cls.name]``, e.g. Panda's longer Grad runs) applied."""
        own = env.method_defaults.get(cls.name, {}) if env is not None else {}
        return dataclasses.replace(cls.base_defaults(), **own)

    def plan(self, formula: Formula, x0: Tensor, generator: torch.Generator, also_keep=None) -> Plans:
        """Candidate plans for ``formula`` from ``x0`` (n,), random draws from ``generator``.
        A method that draws its plans in pieces keeps of each the best it ranks and the indices
        ``also_keep(controls, predicted)`` returns (the caller's other scores' best); one that
        returns every plan it drew ignores it."""
        raise NotImplementedError


METHODS: Registry[type[Method]] = Registry("method", base=Method)
"""Every method, by ``name``; ``METHODS[name]`` of an unknown name lists the choices."""


def classical() -> list[str]:
    """The methods that plan without a trained run (grad, grad_lite, cem), sorted."""
    return sorted(name for name in METHODS if name != TRAINED)

register = METHODS.register
"""Class decorator: add a method (a :class:`Method`) under ``cls.name``; a name another method
has is refused."""


def make(name: str, env, **kwargs: Any) -> Method:
    """The method registered as ``name`` for ``env``; an unknown name lists the choices."""
    cls = METHODS[name]
    if cls.needs_dynamics and env.simulated:
        raise ValueError(f"method {name!r} optimises through differentiable dynamics, which the "
                         f"simulated env {env.name!r} does not have; use a trained run")
    return cls(env, **kwargs)
