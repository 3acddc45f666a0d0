"""The fused Mish equals torch's Mish in value and gradient, and falls back when compiling fails."""

import pytest
import torch
import torch.nn.functional as F

from backbones import mish as mish_module
from backbones.mish import SMALL, FusedMish, mish, mish_one_exp


@pytest.mark.parametrize("dtype, tol", [(torch.float64, 1e-12), (torch.float32, 1e-5), (torch.bfloat16, 0.0), (torch.float16, 0.0)])
# (bf16 and fp16 are computed in fp32 inside, as ATen does: equal to the last bit)
def test_fused_mish_matches_torch(dtype, tol):
    x = (torch.randn(SMALL, generator=torch.Generator().manual_seed(0), dtype=torch.float64) * 8).to(dtype)
    ours, theirs = x.clone().requires_grad_(), x.clone().requires_grad_()
    mish(ours).sum().backward()
    F.mish(theirs).sum().backward()
    assert torch.allclose(mish(x), F.mish(x), atol=tol, rtol=tol)
    assert torch.allclose(ours.grad, theirs.grad, atol=tol, rtol=tol)


def test_one_exp_formula_in_the_tails():
    x = torch.tensor([-200.0, -30.0, -1.0, 0.0, 1.0, 19.0, 21.0, 200.0], dtype=torch.float64)
    assert torch.allclose(mish_one_exp(x), x * torch.tanh(F.softplus(x)), rtol=1e-12, atol=1e-300)
    assert torch.autograd.gradcheck(mish_one_exp, (torch.randn(16, dtype=torch.float64, requires_grad=True),))


def test_falls_back_to_torch_when_compiling_fails(monkeypatch):
    def broken(x):
        raise RuntimeError("no compiler")

    monkeypatch.setattr(mish_module, "_compiled", broken)
    monkeypatch.setitem(mish_module._state, "enabled", True)
    x = torch.randn(SMALL)
    with pytest.warns(UserWarning, match="fused Mish unavailable"):
        y = FusedMish()(x)
    assert torch.equal(y, F.mish(x))
    assert mish_module._state["enabled"] is False


def test_small_tensors_use_atens_mish_and_large_ones_the_fused_kernel(monkeypatch):
    calls = []
    monkeypatch.setattr(mish_module, "_compiled", lambda x: calls.append(x.numel()) or mish_one_exp(x))
    monkeypatch.setitem(mish_module._state, "enabled", True)
    small, large = torch.randn(SMALL - 1), torch.randn(2, SMALL // 2)
    assert torch.equal(mish(small), F.mish(small))
    assert torch.allclose(mish(large), F.mish(large), atol=1e-5)
    assert calls == [SMALL]
