"""Generative backbones over trajectories, picked by name: ``make("flow", channels=4)``.

Config name = registry key = file name (``flow`` -> ``backbones/flow.py`` -> ``FlowMatching``).
Every backbone is an ``nn.Module`` with the same small interface:

- ``loss(x1, cond) -> scalar``: training loss on clean trajectories x1: (B, T, C), cond: (B, D);
- ``sample(cond, steps, guide=None, generator=None) -> (B, T, C)``.

``guide`` is an optional callable ``guide(x, t) -> (B, T, C)`` of the current sample x: (B, T, C)
and the network's normalised time t: (B,) in [0, 1]; it is evaluated with gradients enabled (a
guide may differentiate a cost with respect to x), and a guide returning zeros reproduces the
unguided samples exactly.
"""

from __future__ import annotations

from torch import nn

BACKBONES: dict[str, type[nn.Module]] = {}


def register(cls: type[nn.Module]) -> type[nn.Module]:
    """Class decorator: add a backbone under ``cls.name``, which must be its file's name."""
    module = cls.__module__.rsplit(".", 1)[-1]
    if cls.name != module:
        raise ValueError(f"backbone {cls.__name__} is named {cls.name!r} but lives in {module}.py")
    BACKBONES[cls.name] = cls
    return cls


def make(name: str, **kwargs) -> nn.Module:
    """The backbone registered as ``name``, built with ``kwargs``; an unknown name lists the choices."""
    if name not in BACKBONES:
        raise ValueError(f"unknown backbone {name!r}; choose one of {sorted(BACKBONES)}")
    return BACKBONES[name](**kwargs)


from backbones import ctg, ddpm, flow, ltldog  # noqa: F401  (fill the registry)

__all__ = ["BACKBONES", "make", "register"]
