"""One training step of each encoder with the study's planner: every item encoded against
each distinct formula encoded once, at several encoder widths.

    python bench/bench_study_step.py --data DIR [--encoders gcn gru transformer treelstm]
                                     [--widths 256 64] [--repeats 5] [--protocol strict]
                                     [--modes every dedup spec]

``scale=study`` (flow, MLP width 32, fp32) at batch 256 on real training batches of ``DIR``
(a Linear dataset; ``--batch`` another size): collating the batch, forward, backward and Adam; medians of
``--repeats`` timings of 3 steps each after one warm-up, the modes interleaved so that they
share the machine's state. Modes (issue #43, item 1):

- ``every``: one encoder row per item (before: the data module's behaviour until #43);
- ``dedup``: the same random batches, each distinct formula encoded once (``cond_index``);
- ``spec``: batches of ``trainer.spec_batches=true`` (a specification's demonstrations side
  by side, encoded once).

Each line gives the mean number of formulas encoded per batch, and the largest difference
between the ``every`` and ``dedup`` losses of one batch (the same draws). Run it alone.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time
from pathlib import Path

import torch

MODES = ("every", "dedup", "spec")


def batches_of(order: list[int], size: int, count: int) -> list[list[int]]:
    """The first ``count`` full batches of ``order``."""
    full = [order[k:k + size] for k in range(0, len(order) - size + 1, size)]
    return full[:count]


def bench(encoder: str, width: int, data: Path, repeats: int, protocol: str, modes: list[str],
          size: int = 256) -> dict:
    from ablate.config import compose
    from ablate.data.module import SpecGroupedSampler, STLDataModule, load_dataset
    from ablate.factory import build_planner

    manifest, _, _ = load_dataset(data)
    extra = ["encoder.max_len=4096"] if encoder == "transformer" else []
    cfg = compose(["scale=study", f"protocol={protocol}", f"encoder={encoder}", f"encoder.hidden={width}",
                   f"encoder.out_dim={width}", *extra])
    torch.manual_seed(0)
    planner, _ = build_planner(cfg, manifest["stats"])
    kind = type(planner.encoder)
    modules = {d: STLDataModule(data, batch_size=size, featurize=kind.featurize, collate=kind.collate, dedup=d)
               for d in (False, True)}
    for m in modules.values():
        m.setup()
    train = modules[True].datasets["train"]
    items = [train[i] for i in range(len(train))]
    generator = torch.Generator().manual_seed(0)
    random_order = torch.randperm(len(items), generator=generator).tolist()
    torch.manual_seed(0)
    spec_order = list(SpecGroupedSampler(train.spec))
    count = min(len(random_order) // size, 8)
    if not count:
        raise SystemExit(f"{data}: {len(items)} training items, fewer than one batch of {size}")
    plans = {"every": (modules[False], batches_of(random_order, size, count)),
             "dedup": (modules[True], batches_of(random_order, size, count)),
             "spec": (modules[True], batches_of(spec_order, size, count))}
    optimizer = torch.optim.Adam(planner.parameters(), lr=1e-4)
    cycles = {m: itertools.cycle(plans[m][1]) for m in modes}
    formulas = {m: statistics.mean(len({items[i]["cond_key"] for i in b}) if m != "every" else len(b)
                                   for b in plans[m][1]) for m in modes}

    def loss_of(mode: str, indices: list[int]) -> torch.Tensor:
        batch = plans[mode][0].collate([items[i] for i in indices])
        return planner.backbone.loss(planner.rows(batch), planner.batch_condition(batch))

    def step(mode: str) -> None:
        loss = loss_of(mode, next(cycles[mode]))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    differences = []
    for indices in plans["every"][1][:2]:  # the same batch and draws both ways
        losses = []
        for mode in ("every", "dedup"):
            torch.manual_seed(1)
            with torch.no_grad():
                losses.append(loss_of(mode, indices).item())
        differences.append(abs(losses[0] - losses[1]))
    for mode in modes:
        step(mode)  # warm-up
    times: dict[str, list[float]] = {m: [] for m in modes}
    for _ in range(repeats):
        for mode in modes:
            start = time.perf_counter()
            for _ in range(3):
                step(mode)
            times[mode].append((time.perf_counter() - start) / 3)
    return {"seconds": {m: statistics.median(t) for m, t in times.items()}, "formulas": formulas,
            "loss_difference": max(differences), "batches": count}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--encoders", nargs="+", default=["gcn", "gru", "transformer", "treelstm"])
    parser.add_argument("--widths", nargs="+", type=int, default=[256, 64])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--protocol", default="strict", choices=["strict", "paper"])
    parser.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    parser.add_argument("--batch", type=int, default=256)
    args = parser.parse_args()
    from machine import cpu_model

    print(f"{cpu_model()}, {torch.get_num_threads()} torch threads, torch {torch.__version__}, "
          f"protocol={args.protocol}, batch {args.batch}")
    heads = " | ".join(f"{m}: s / step (formulas)" for m in args.modes)
    print(f"| encoder | width | {heads} | {args.modes[-1]} / {args.modes[0]} | max loss difference |")
    print("|---|---|" + "---|" * len(args.modes) + "---|---|")
    for encoder in args.encoders:
        for width in args.widths:
            r = bench(encoder, width, args.data, args.repeats, args.protocol, args.modes, args.batch)
            cells = " | ".join(f"{r['seconds'][m]:.3f} ({r['formulas'][m]:.0f})" for m in args.modes)
            ratio = r["seconds"][args.modes[-1]] / r["seconds"][args.modes[0]]
            print(f"| {encoder} | {width} | {cells} | {ratio:.2f} | {r['loss_difference']:.1e} |", flush=True)


if __name__ == "__main__":
    main()
