"""Linear attention over time for the temporal U-Net (``model.attention=true``).

The reference code (mengyuest/TeLoGraF ``z_diffuser.py``, as in Janner et al.'s diffuser)
forces a residual, pre-norm linear attention after the two residual blocks of every U-Net
level: ``x + LinearAttention(LayerNorm(x))``, on (B, C, T), with

- LayerNorm over the channels at each time step, a learned gain and bias per channel;
- q, k, v = 1x1 convolutions of x (no bias), 4 heads of 32 channels each;
- k softmaxed over time, q scaled by 32^-1/2, context = k v^T per head (32 x 32), out =
  context^T q, then a 1x1 convolution (with bias) back to C channels.

Its cost is linear in T (no T x T matrix).
"""

from __future__ import annotations

from torch import Tensor, nn

HEADS, HEAD_DIM = 4, 32


class LinearAttention(nn.Module):
    """x: (B, C, T) -> (B, C, T)."""

    def __init__(self, channels: int, heads: int = HEADS, head_dim: int = HEAD_DIM) -> None:
        super().__init__()
        self.heads, self.scale = heads, head_dim ** -0.5
        self.to_qkv = nn.Conv1d(channels, 3 * heads * head_dim, 1, bias=False)
        self.to_out = nn.Conv1d(heads * head_dim, channels, 1)

    def forward(self, x: Tensor) -> Tensor:
        B, _, T = x.shape
        q, k, v = (t.reshape(B, self.heads, -1, T) for t in self.to_qkv(x).chunk(3, dim=1))  # (B, h, d, T)
        context = k.softmax(dim=-1) @ v.transpose(-1, -2)  # (B, h, d, d): sum over time of k_d v_e
        out = context.transpose(-1, -2) @ (q * self.scale)  # (B, h, e, T)
        return self.to_out(out.reshape(B, -1, T))


class ResidualAttention(nn.Module):
    """``x + LinearAttention(LayerNorm over channels(x))``: x (B, C, T) -> (B, C, T)."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(channels)
        self.attention = LinearAttention(channels)

    def forward(self, x: Tensor) -> Tensor:
        normed = self.norm(x.transpose(1, 2)).transpose(1, 2)
        return x + self.attention(normed)
