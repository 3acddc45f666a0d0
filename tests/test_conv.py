"""backbones.conv.Conv1d: nn.Conv1d's values and gradients, with the matrix-product weight
gradient checked against torch's own convolution backward and against finite differences."""

import pytest
import torch
from torch import Tensor, nn

from backbones.conv import (
    MATMUL_GRAD_MIN_CHANNELS,
    Conv1d,
    _MatmulGradConv1d,
    window_columns,
)


def twins(cin: int, cout: int, kernel: int, dtype=torch.float32) -> tuple[nn.Conv1d, Conv1d]:
    torch.manual_seed(0)
    reference = nn.Conv1d(cin, cout, kernel, padding=kernel // 2).to(dtype)
    fast = Conv1d(cin, cout, kernel, padding=kernel // 2).to(dtype)
    fast.load_state_dict(reference.state_dict())
    return reference, fast


def grads(conv: nn.Module, x: Tensor, g: Tensor, autocast: bool = False):
    x = x.clone().requires_grad_(True)
    conv.zero_grad()
    with torch.autocast("cpu", torch.bfloat16, enabled=autocast):
        y = conv(x)
    y.backward(g.to(y.dtype))
    return y.detach().float(), x.grad, conv.weight.grad, conv.bias.grad



def test_window_columns_are_the_padded_windows():
    x = torch.arange(2 * 3 * 4, dtype=torch.float32).view(2, 3, 4)
    cols = window_columns(x, kernel=3, padding=1)  # (2*4, 3*3)
    padded = torch.nn.functional.pad(x, (1, 1))
    for b in range(2):
        for t in range(4):
            expected = torch.stack([padded[b, :, t + j] for j in range(3)])  # (tap, channel)
            assert torch.equal(cols[b * 4 + t], expected.flatten())


@pytest.mark.parametrize("kernel", [1, 5])
@pytest.mark.parametrize("cin,cout,length", [(128, 32, 16), (256, 128, 8)])
def test_matches_nn_conv1d_under_bf16_autocast(kernel, cin, cout, length):
    reference, fast = twins(cin, cout, kernel)
    x, g = torch.randn(16, cin, length), torch.randn(16, cout, length)
    with torch.autocast("cpu", torch.bfloat16):
        assert fast.uses_matmul_grad(x)
    (ya, *ga), (yb, *gb) = grads(reference, x, g, autocast=True), grads(fast, x, g, autocast=True)
    assert torch.equal(yb, ya)  # the same bf16 convolution
    for a, b in zip(ga, gb):
        assert a.dtype == b.dtype == torch.float32
        assert (b - a).abs().max() <= 0.01 * a.abs().max()  # bf16 rounding of sums taken in another order


def test_matches_nn_conv1d_with_bf16_weights():
    reference, fast = twins(128, 16, 5, torch.bfloat16)
    x, g = torch.randn(4, 128, 8, dtype=torch.bfloat16), torch.randn(4, 16, 8)
    assert fast.uses_matmul_grad(x)
    for a, b in zip(grads(reference, x, g), grads(fast, x, g)):
        assert a.dtype == b.dtype
        assert (b.float() - a.float()).abs().max() <= 0.01 * a.float().abs().max()


def test_fp32_keeps_torch_own_gradient():
    reference, fast = twins(256, 32, 5)
    x, g = torch.randn(3, 256, 8), torch.randn(3, 32, 8)
    assert not fast.uses_matmul_grad(x)
    for a, b in zip(grads(reference, x, g), grads(fast, x, g)):
        assert torch.equal(b, a)


def test_gradcheck_in_float64():
    """The matrix-product backward itself, against finite differences."""
    torch.manual_seed(0)
    x = torch.randn(2, 6, 7, dtype=torch.float64, requires_grad=True)
    w = torch.randn(3, 6, 5, dtype=torch.float64, requires_grad=True)
    b = torch.randn(3, dtype=torch.float64, requires_grad=True)
    for padding in (0, 2):
        def apply(x, w, b, padding=padding):
            return _MatmulGradConv1d.apply(x, w, b, padding, torch.float64)

        assert torch.autograd.gradcheck(apply, (x, w, b))


def test_plain_conv_where_the_matmul_does_not_pay():
    narrow = Conv1d(MATMUL_GRAD_MIN_CHANNELS - 1, 8, 5, padding=2)
    wide = Conv1d(MATMUL_GRAD_MIN_CHANNELS, 8, 5, padding=2)
    strided = Conv1d(MATMUL_GRAD_MIN_CHANNELS, 8, 3, stride=2, padding=1)
    x = torch.randn(2, MATMUL_GRAD_MIN_CHANNELS, 8)
    with torch.autocast("cpu", torch.bfloat16):
        assert not narrow.uses_matmul_grad(x[:, 1:])
        assert not strided.uses_matmul_grad(x)
        assert wide.uses_matmul_grad(x)
        with torch.no_grad():  # sampling: nn.Conv1d's forward
            assert not wide.uses_matmul_grad(x)
