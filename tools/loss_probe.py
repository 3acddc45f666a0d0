"""A short learning-curve probe: train a planner from scratch for N steps (Adam at the
config's ``optim.lr``, constant) and print, at a third, two thirds and the end, the training
loss and the flow-matching loss per channel (controls first, then states) on two val
batches with fixed noise. Enough to compare networks, widths and learning rates in minutes
before a full ``ablate fit``; the numbers are not a trained model's.

    python tools/loss_probe.py STEPS env=pointmaze scale=study model.net=unet model.dim=8 ...
"""

from __future__ import annotations

import sys
import time

import torch

from ablate.config import compose
from ablate.data.shards import read_json
from ablate.factory import build_planner, data_module, dataset_root


def val_loss_per_channel(planner, loader, batches: int = 2) -> list[float]:
    """Mean (v - (x1 - x0))^2 per channel over ``batches`` val batches, noise and times fixed."""
    planner.eval()
    generator, total, n = torch.Generator().manual_seed(1), 0.0, 0
    with torch.no_grad():
        for i, batch in enumerate(loader):
            if i == batches:
                break
            rows = planner.rows(batch)
            cond = planner.batch_condition(batch)
            x0, t = torch.randn(rows.shape, generator=generator), torch.rand(len(rows), generator=generator)
            xt = t[:, None, None] * rows + (1 - t[:, None, None]) * x0
            total = total + (planner.backbone.velocity(xt, t, cond) - (rows - x0)).square().mean((0, 1))
            n += 1
    planner.train()
    return [round(v, 3) for v in (total / n).tolist()]


def main(argv: list[str]) -> None:
    if not argv or not argv[0].isdigit():
        sys.exit(__doc__)
    steps, overrides = int(argv[0]), argv[1:]
    torch.manual_seed(0)
    cfg = compose(overrides)
    root = dataset_root(cfg)
    planner, _ = build_planner(cfg, read_json(root / "dataset.json")["stats"])
    data = data_module(cfg, root, planner)
    data.setup("fit")
    optimizer = torch.optim.Adam(planner.parameters(), cfg.optim.lr)
    batches, start = iter(data.train_dataloader()), time.perf_counter()
    for step in range(1, steps + 1):
        try:
            batch = next(batches)
        except StopIteration:
            batches = iter(data.train_dataloader())
            batch = next(batches)
        loss = planner.backbone.loss(planner.rows(batch), planner.batch_condition(batch))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if step % max(1, steps // 3) == 0 or step == steps:
            print(f"step {step}  loss {loss.item():.3f}  val per channel {val_loss_per_channel(planner, data.val_dataloader())}"
                  f"  {time.perf_counter() - start:.0f} s", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
