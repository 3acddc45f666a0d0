"""The networks a backbone can use, picked by name (``model.net``): ``unet`` (the temporal
U-Net of the paper, the default) or ``mlp`` (``backbones.mlp``, far cheaper per call).

A backbone calls its network through :func:`call_network`, so that ``trainer.compile``
(:func:`compile_for_training`) can route training steps through ``torch.compile``."""

from __future__ import annotations

import warnings
from collections.abc import Callable

import torch
from torch import Tensor, nn

from ablate.registry import Registry
from backbones.mlp import TrajectoryMLP
from backbones.unet import TemporalUNet

# name -> builder(channels, horizon, cond_dim, dim)
NETWORKS: Registry[Callable[[int, int, int, int], nn.Module]] = Registry("network")
NETWORKS.register(lambda channels, horizon, cond_dim, dim: TemporalUNet(channels, cond_dim, dim), name="unet")
NETWORKS.register(TrajectoryMLP, name="mlp")
WITH_ATTENTION = {"unet": lambda channels, horizon, cond_dim, dim: TemporalUNet(channels, cond_dim, dim, attention=True)}


def make_network(net: str, channels: int, horizon: int, cond_dim: int, dim: int, attention: bool = False) -> nn.Module:
    """The network ``net``: x (B, T, C), t (B,), cond (B, cond_dim) -> (B, T, C), for horizon T;
    an unknown name lists the choices. ``attention``: the U-Net's linear attention at every
    level (``model.attention``; a network without attention refuses it)."""
    NETWORKS[net]  # an unknown name lists the choices
    if attention and net not in WITH_ATTENTION:
        raise ValueError(f"model.attention=true: the {net} network has no attention; use model.net=unet")
    network = (WITH_ATTENTION[net] if attention else NETWORKS[net])(channels, horizon, cond_dim, dim)
    network.check_horizon(horizon)
    return network


def compile_for_training(backbone: nn.Module, backend: str | Callable = "inductor") -> None:
    """From now on, ``backbone.net``'s calls in training mode with gradients (training steps) run
    through ``torch.compile`` (dynamic shapes: one graph for every batch size, compiled at the
    first step); other calls (validation, sampling, guidance) stay eager, which spares a second
    compile of about a minute on a CPU for little gain there. Parameters and the state dict are
    the network's own, unchanged; the compiled wrapper is not a registered submodule."""
    object.__setattr__(backbone, "compiled_net", torch.compile(backbone.net, dynamic=True, backend=backend))


def call_network(backbone: nn.Module, x: Tensor, t: Tensor, cond: Tensor) -> Tensor:
    """``backbone.net(x, t, cond)``: x (B, T, C), t (B,), cond (B, cond_dim) -> (B, T, C); the
    compiled network where :func:`compile_for_training` asked for it and this is a training call.
    Where compiling fails (for example no C++ compiler), a warning is given once and the
    network runs eager from then on."""
    compiled = backbone.__dict__.get("compiled_net")
    if compiled is not None and backbone.training and torch.is_grad_enabled():
        try:
            return compiled(x, t, cond)
        except torch._dynamo.exc.BackendCompilerFailed as error:
            del backbone.__dict__["compiled_net"]
            warnings.warn(f"trainer.compile: compiling the network failed ({type(error.inner_exception).__name__}); "
                          "training eager", stacklevel=2)
    return backbone.net(x, t, cond)
