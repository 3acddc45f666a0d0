"""Numeric precision: bf16 mixed precision where the hardware computes bf16 natively, fp32
elsewhere.

``precision: auto`` (the default for ``trainer.precision`` and ``eval.precision``) means
bf16 autocast on a GPU that supports bf16 or on a CPU with AMX / AVX-512 BF16 instructions,
and plain fp32 on anything else (where bf16 is emulated and slower). Only the network runs in
bf16: sampling keeps the trajectory itself, the dynamics, guidance and robustness in fp32.
"""

from __future__ import annotations

import contextlib
from functools import cache
from pathlib import Path

import torch

SAMPLING = {"auto", "bf16", "fp32"}


@cache
def cpu_has_native_bf16() -> bool:
    """True if /proc/cpuinfo lists ``amx_bf16`` or ``avx512_bf16`` (False where it cannot be read)."""
    try:
        return lists_native_bf16(Path("/proc/cpuinfo").read_text())
    except OSError:
        return False


def lists_native_bf16(cpuinfo: str) -> bool:
    """Whether a /proc/cpuinfo text names a bf16 instruction set (AMX or AVX-512 BF16)."""
    return bool(set(cpuinfo.split()) & {"amx_bf16", "avx512_bf16"})


def native_bf16(device: torch.device | str) -> bool:
    """Whether bf16 mixed precision is fast on ``device`` (cpu or cuda)."""
    device = torch.device(device)
    if device.type == "cuda":
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported()
    return device.type == "cpu" and cpu_has_native_bf16()


def trainer_precision(setting: str, device: torch.device | str) -> str:
    """Lightning's precision for ``trainer.precision``: ``auto`` -> ``bf16-mixed`` or ``32-true``."""
    if str(setting) != "auto":
        return str(setting)
    return "bf16-mixed" if native_bf16(device) else "32-true"


def sampling_dtype(setting: str, device: torch.device | str) -> torch.dtype | None:
    """The autocast dtype for sampling (``eval.precision``): bf16 or None (fp32)."""
    if setting not in SAMPLING:
        raise ValueError(f"eval.precision must be one of {', '.join(sorted(SAMPLING))}, got {setting!r}")
    if setting == "auto":
        return torch.bfloat16 if native_bf16(device) else None
    return torch.bfloat16 if setting == "bf16" else None


def autocast(device: torch.device | str, dtype: torch.dtype | None):
    """``torch.autocast`` on ``device`` with ``dtype``; a no-op context for None."""
    if dtype is None:
        return contextlib.nullcontext()
    return torch.autocast(torch.device(device).type, dtype=dtype)


def full_precision(device: torch.device | str):
    """Autocast switched off on ``device``: for guidance and dynamics inside a bf16 sampler."""
    return torch.autocast(torch.device(device).type, enabled=False)
