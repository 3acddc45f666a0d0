"""``Conv1d`` with a faster bf16 weight gradient on the CPU.

oneDNN's CPU bf16 weight gradient of a wide 1-D convolution is slow: at 256 channels x 8
steps x batch 256 (the U-Net's lowest level) it takes 8.5 ms against 2.8 ms for the whole
forward (this project's 2-core Xeon with AMX). The same gradient as one matrix product,
``cols^T @ grad`` with ``cols`` the (B*T, k*cin) windows of the padded input, takes 2.2 ms.
The input gradient stays a transposed convolution (what oneDNN computes too).

:class:`Conv1d` is ``nn.Conv1d`` (same parameters, same state dict, same forward) whose
backward uses that product when it pays: on the CPU, in bf16 (autocast or bf16 weights),
stride 1, no dilation or groups, and at least ``MATMUL_GRAD_MIN_CHANNELS`` input channels
(below that, and in fp32, oneDNN's own gradient is as fast or faster). Everywhere else, and
without gradients (sampling), it is ``nn.Conv1d`` unchanged.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

MATMUL_GRAD_MIN_CHANNELS = 128


def window_columns(x: Tensor, kernel: int, padding: int) -> Tensor:
    """x: (B, C, T) -> (B*T_out, kernel*C): row (b, t) holds x[b, :, t - padding + j] for j < kernel,
    tap-major (j, c), zeros outside; T_out = T + 2*padding - kernel + 1 (stride 1)."""
    B, C, T = x.shape
    rows = F.pad(x, (padding, padding)).transpose(1, 2).contiguous()  # (B, T + 2p, C)
    t_out = T + 2 * padding - kernel + 1
    return rows.as_strided((B, t_out, kernel * C), ((T + 2 * padding) * C, C, 1)).reshape(B * t_out, kernel * C)


class _MatmulGradConv1d(torch.autograd.Function):
    """conv1d(x, w, b, padding) in ``dtype``; backward: input gradient by conv_transpose1d,
    weight gradient by one matrix product of the input's windows with the output gradient."""

    @staticmethod
    def forward(ctx, x: Tensor, weight: Tensor, bias: Tensor | None, padding: int, dtype: torch.dtype) -> Tensor:
        xc, wc = x.to(dtype), weight.to(dtype)
        bc = None if bias is None else bias.to(dtype)
        ctx.save_for_backward(xc, wc)
        ctx.padding, ctx.has_bias = padding, bias is not None
        ctx.dtypes = (x.dtype, weight.dtype, None if bias is None else bias.dtype)
        with torch.autocast(x.device.type, enabled=False):
            return F.conv1d(xc, wc, bc, padding=padding)

    @staticmethod
    def backward(ctx, grad: Tensor):
        x, w = ctx.saved_tensors
        grad = grad.to(x.dtype)
        cout, cin, k = w.shape
        x_dtype, w_dtype, b_dtype = ctx.dtypes
        gx = gw = gb = None
        if ctx.needs_input_grad[0]:
            gx = F.conv_transpose1d(grad, w, padding=ctx.padding).to(x_dtype)
        if ctx.needs_input_grad[1]:
            rows = grad.transpose(1, 2).reshape(-1, cout)  # (B*T, cout)
            gw = (rows.T @ window_columns(x, k, ctx.padding)).view(cout, k, cin).transpose(1, 2).to(w_dtype)
        if ctx.has_bias and ctx.needs_input_grad[2]:
            gb = grad.sum((0, 2)).to(b_dtype)
        return gx, gw, gb, None, None


class Conv1d(nn.Conv1d):
    """``nn.Conv1d``: (B, cin, T) -> (B, cout, T'), with the matrix-product weight gradient
    where it is faster (see the module docstring)."""

    def uses_matmul_grad(self, x: Tensor) -> bool:
        return (x.device.type == "cpu" and torch.is_grad_enabled() and compute_dtype(x, self.weight) == torch.bfloat16
                and self.stride == (1,) and self.dilation == (1,) and self.groups == 1
                and self.padding_mode == "zeros" and isinstance(self.padding, tuple)
                and self.in_channels >= MATMUL_GRAD_MIN_CHANNELS)

    def forward(self, x: Tensor) -> Tensor:
        if not self.uses_matmul_grad(x):
            return super().forward(x)
        return _MatmulGradConv1d.apply(x, self.weight, self.bias, self.padding[0], torch.bfloat16)


def compute_dtype(x: Tensor, weight: Tensor) -> torch.dtype | None:
    """The dtype a convolution of x with weight runs in: autocast's where it is on, else the
    common dtype of both (None where they differ, which nn.Conv1d rejects)."""
    if torch.is_autocast_enabled(x.device.type):
        return torch.get_autocast_dtype(x.device.type)
    return x.dtype if x.dtype == weight.dtype else None
