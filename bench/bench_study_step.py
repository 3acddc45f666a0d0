"""One training step of each encoder with the study's planner, at several encoder widths.

    python bench/bench_study_step.py --data DIR [--encoders gcn gru transformer treelstm]
                                     [--widths 256 64] [--repeats 5]

``scale=study`` (flow, MLP width 32, fp32) at batch 256 on real training batches of ``DIR``
(a Linear dataset, e.g. the study's 10k one): forward, backward and Adam, medians of
``--repeats`` timings of 3 steps each after one warm-up, in this process with every core it
may use. What it answers: how much of a study cell's training the encoder costs, and what a
narrower encoder saves (docs/study.md). Run it alone.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch


def step_seconds(encoder: str, width: int, data: Path, repeats: int) -> float:
    from ablate.config import compose
    from ablate.data.module import STLDataModule, load_dataset
    from ablate.factory import build_planner

    manifest, _, _ = load_dataset(data)
    extra = ["encoder.max_len=4096"] if encoder == "transformer" else []
    cfg = compose(["scale=study", f"encoder={encoder}", f"encoder.hidden={width}", f"encoder.out_dim={width}", *extra])
    torch.manual_seed(0)
    planner, _ = build_planner(cfg, manifest["stats"])
    kind = type(planner.encoder)
    module = STLDataModule(data, batch_size=256, featurize=kind.featurize, collate=kind.collate)
    module.setup()
    batches = iter(module.train_dataloader())
    optimizer = torch.optim.Adam(planner.parameters(), lr=1e-4)

    def step() -> None:
        batch = next(batches)
        loss = planner.backbone.loss(planner.rows(batch), planner.condition(batch["cond"], batch["x0"]))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    step()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(3):
            step()
        times.append((time.perf_counter() - start) / 3)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--encoders", nargs="+", default=["gcn", "gru", "transformer", "treelstm"])
    parser.add_argument("--widths", nargs="+", type=int, default=[256, 64])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    from machine import cpu_model

    print(f"{cpu_model()}, {torch.get_num_threads()} torch threads, torch {torch.__version__}")
    print("| encoder | width | s / step (batch 256) |\n|---|---|---|")
    for encoder in args.encoders:
        for width in args.widths:
            print(f"| {encoder} | {width} | {step_seconds(encoder, width, args.data, args.repeats):.3f} |", flush=True)


if __name__ == "__main__":
    main()
