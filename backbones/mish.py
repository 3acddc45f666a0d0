"""Mish, ``x * tanh(softplus(x))``, as one fused kernel.

ATen's CPU Mish evaluates three transcendental functions per element and was a fifth of a
U-Net training step here (``bench/bench_train.py``). The same function written with one
``exp``, ``tanh(softplus(x)) = n (n + 2) / (n (n + 2) + 2)`` with ``n = e^x``, and compiled
by ``torch.compile`` (forward and backward each one loop) is about 3x faster. The first call
for each dtype / grad mode compiles (seconds); where compiling fails (for example no C++
compiler), a warning is given once and ATen's Mish is used from then on. Set
``ABLATE_FUSED_MISH=0`` to always use ATen's.
"""

from __future__ import annotations

import functools
import os
import warnings

import torch
import torch.nn.functional as F
from torch import Tensor, nn

_state = {"enabled": os.environ.get("ABLATE_FUSED_MISH", "1") != "0"}


def mish_one_exp(x: Tensor) -> Tensor:
    """Mish with one exp; exact in float arithmetic up to rounding (x clamped inside the exp
    at 20, where tanh(softplus(x)) is 1 to float64 precision). bf16 / fp16 inputs are
    computed in fp32 (as ATen does), forward and backward, and returned in their dtype."""
    y = x if x.dtype == torch.float64 else x.float()
    n = torch.exp(y.clamp(max=20.0))
    a = n * (n + 2.0)
    return (y * a / (a + 2.0)).to(x.dtype)


@functools.cache
def _kernel():
    """``mish_one_exp`` compiled, made at the first call: importing torch's compiler costs
    seconds, which every process that imports a backbone would otherwise pay."""
    return torch.compile(mish_one_exp, dynamic=True)


def _compiled(x: Tensor) -> Tensor:
    return _kernel()(x)


# Below this many elements the compiled call's fixed cost (about 25 us a call on one core)
# outweighs its faster loop, and ATen's Mish is quicker (measured crossover 4K-16K elements).
SMALL = 8192


def mish(x: Tensor) -> Tensor:
    """Mish of any shape; the fused kernel where it compiles and the tensor has at least
    ``SMALL`` elements, ATen's otherwise."""
    if torch.compiler.is_compiling():  # inside a compiled model: traced into its graph
        return mish_one_exp(x)
    if _state["enabled"] and x.numel() >= SMALL:
        try:
            return _compiled(x)
        except Exception as error:  # noqa: BLE001 (any compiler toolchain failure: fall back)
            _state["enabled"] = False
            warnings.warn(f"fused Mish unavailable ({type(error).__name__}); using torch's Mish", stacklevel=2)
    return F.mish(x)


class FusedMish(nn.Module):
    """Drop-in for ``nn.Mish``: (...) -> (...)."""

    def forward(self, x: Tensor) -> Tensor:
        return mish(x)
