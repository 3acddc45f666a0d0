"""backbones.conv.Conv1d: nn.Conv1d's values and gradients, with the matrix-product weight
gradient checked against torch's own convolution backward and against finite differences."""

import pytest
import torch
import torch.nn.functional as F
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


BF16_EPS = torch.finfo(torch.bfloat16).eps  # 2^-7: the gap between 1 and the next bf16


def exact_grads(x: Tensor, w: Tensor, g: Tensor, padding: int) -> tuple[Tensor, Tensor, Tensor]:
    """Input, weight and bias gradients of conv1d in float64 (exact for bf16 inputs up to
    float64 rounding): x (B, cin, T), w (cout, cin, k), g (B, cout, T)."""
    x, w = x.double().requires_grad_(True), w.double().requires_grad_(True)
    b = torch.zeros(w.shape[0], dtype=torch.float64, requires_grad=True)
    F.conv1d(x, w, b, padding=padding).backward(g.double())
    return x.grad, w.grad, b.grad


def assert_within_bf16_sum_error(got: Tensor, x: Tensor, w: Tensor, g: Tensor, padding: int, roundings: int,
                                 which: int) -> None:
    """Each gradient entry is a sum of products; summed in bf16 with at most ``roundings``
    roundings of a partial sum (each off by at most eps/2 of it, and a partial sum is at most
    the sum of |terms|), an entry is within ``roundings * eps/2 * sum |terms|`` of the exact
    value. ``sum |terms|`` is the same gradient of |x|, |w|, |g|: it grows with the reduction
    length (B*T terms for the weight, cout*k for the input), as the error of a long sum does.
    The bound holds whatever the order of the sum (oneDNN's on an AVX2 CPU, where bf16 is
    emulated, is not the one on a CPU with AMX), and a wrong gradient is off by about the
    entry itself, far more."""
    exact = exact_grads(x, w, g, padding)[which]
    bound = roundings * BF16_EPS / 2 * exact_grads(x.abs(), w.abs(), g.abs(), padding)[which]
    excess = (got.double() - exact).abs() - bound
    assert excess.max() <= 0, f"off by {float(excess.max())} more than the bf16 bound"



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
    bf16 = [t.bfloat16() for t in (x, reference.weight.detach(), g)]  # what autocast computes with
    for which, (a, b) in enumerate(zip(ga, gb)):
        assert a.dtype == b.dtype == torch.float32
        # ours sums in fp32 and rounds once (one bf16 rounding); torch's own on a CPU without
        # native bf16 rounds partial sums too (measured up to 0.94 eps * sum |terms| on an
        # AMD EPYC): both are held to the bound of their summation, against float64
        assert_within_bf16_sum_error(b, *bf16, kernel // 2, roundings=2, which=which)
        assert_within_bf16_sum_error(a, *bf16, kernel // 2, roundings=4, which=which)


def test_matches_nn_conv1d_with_bf16_weights():
    reference, fast = twins(128, 16, 5, torch.bfloat16)
    x, g = torch.randn(4, 128, 8, dtype=torch.bfloat16), torch.randn(4, 16, 8)
    assert fast.uses_matmul_grad(x)
    (ya, *ga), (yb, *gb) = grads(reference, x, g), grads(fast, x, g)
    assert torch.equal(yb, ya)
    bf16 = (x, reference.weight.detach(), g.bfloat16())
    for which, (a, b) in enumerate(zip(ga, gb)):
        assert a.dtype == b.dtype == torch.bfloat16
        assert_within_bf16_sum_error(b, *bf16, 2, roundings=2, which=which)
        assert_within_bf16_sum_error(a, *bf16, 2, roundings=4, which=which)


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
