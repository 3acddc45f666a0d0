"""Environments, picked by name: ``make("linear")``. Config name = registry key = file name."""

from __future__ import annotations

from envs import antmaze, dubins, linear, panda, pointmaze  # noqa: F401  (fill the registry)
from envs.base import ENVS, Env, Task, make, register

__all__ = ["Env", "Task", "ENVS", "make", "register"]
