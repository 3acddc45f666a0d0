"""The maze U-Net's sampling call by memory layout: a kernel-5 convolution and GroupNorm(8)
at each level's shape, in the U-Net's (B, C, T) layout and channels-last (B, C, 1, T).

    python bench/bench_unet_layout.py [--dim 8] [--batch 1024] [--horizon 512] [--repeats 5]

Inference (no gradients), one thread, fp32, medians of ``--repeats`` calls after one warm-up.
What it answers: whether running the U-Net channels-last would make the mazes' sampling (1024
samples x 512 steps a specification, the U-Net of width 8: docs/study.md) cheaper. oneDNN's
1-D convolution is slow at a few channels; the same convolution as a channels-last 2-D one is
faster there, but GroupNorm is not, and the U-Net has one after every convolution. Run it alone.
"""

from __future__ import annotations

import argparse

import torch
import torch.nn.functional as F

from backbones.unet import GROUPS
from machine import cpu_model  # bench/machine.py (python bench/... puts bench/ on the path)
from timing import median_seconds


def median_ms(fn, repeats: int) -> float:
    return 1e3 * median_seconds(fn, repeats)


def level_row(cin: int, cout: int, batch: int, steps: int, repeats: int) -> list[float]:
    """[conv (B, C, T), conv channels-last, GroupNorm (B, C, T), GroupNorm channels-last] in ms."""
    x = torch.randn(batch, cin, steps)
    w, b = torch.randn(cout, cin, 5), torch.randn(cout)
    h = torch.randn(batch, cout, steps)
    x4 = x[:, :, None].contiguous(memory_format=torch.channels_last)
    h4 = h[:, :, None].contiguous(memory_format=torch.channels_last)
    w4 = w[:, :, None].contiguous(memory_format=torch.channels_last)
    gamma, beta = torch.ones(cout), torch.zeros(cout)
    with torch.inference_mode():
        assert torch.allclose(F.conv1d(x, w, b, padding=2), F.conv2d(x4, w4, b, padding=(0, 2))[:, :, 0], atol=1e-3)
        return [median_ms(lambda: F.conv1d(x, w, b, padding=2), repeats),
                median_ms(lambda: F.conv2d(x4, w4, b, padding=(0, 2)), repeats),
                median_ms(lambda: F.group_norm(h, GROUPS, gamma, beta), repeats),
                median_ms(lambda: F.group_norm(h4, GROUPS, gamma, beta), repeats)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dim", type=int, default=8)
    parser.add_argument("--batch", type=int, default=1024)
    parser.add_argument("--horizon", type=int, default=512)
    parser.add_argument("--channels", type=int, default=6, help="the trajectory's channels (PointMaze: 6)")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"{cpu_model()}, torch {torch.__version__}")
    print(f"U-Net width {args.dim}, batch {args.batch}, horizon {args.horizon}, one thread, fp32, "
          f"medians of {args.repeats} calls, ms\n")
    print("| level | conv (cin -> cout, T) | conv | conv channels-last | GroupNorm | GroupNorm channels-last |")
    print("|---|---|---|---|---|---|")
    cin = args.channels
    for level, mult in enumerate((1, 2, 4, 8)):
        cout, steps = args.dim * mult, args.horizon // 2 ** level
        row = level_row(cin, cout, args.batch, steps, args.repeats)
        print(f"| {level} | {cin} -> {cout}, {steps} | " + " | ".join(f"{v:.1f}" for v in row) + " |")
        cin = cout


if __name__ == "__main__":
    main()
