"""The networks a backbone can use, picked by name (``model.net``): ``unet`` (the temporal
U-Net of the paper, the default) or ``mlp`` (``backbones.mlp``, far cheaper per call)."""

from __future__ import annotations

from collections.abc import Callable

from torch import nn

from backbones.mlp import TrajectoryMLP
from backbones.unet import TemporalUNet

# name -> builder(channels, horizon, cond_dim, dim)
NETWORKS: dict[str, Callable[[int, int, int, int], nn.Module]] = {
    "unet": lambda channels, horizon, cond_dim, dim: TemporalUNet(channels, cond_dim, dim),
    "mlp": TrajectoryMLP,
}


def make_network(net: str, channels: int, horizon: int, cond_dim: int, dim: int) -> nn.Module:
    """The network ``net``: x (B, T, C), t (B,), cond (B, cond_dim) -> (B, T, C), for horizon T."""
    if net not in NETWORKS:
        raise ValueError(f"unknown network {net!r}; choose one of {sorted(NETWORKS)}")
    network = NETWORKS[net](channels, horizon, cond_dim, dim)
    network.check_horizon(horizon)
    return network
