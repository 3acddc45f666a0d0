"""Training and sampling benchmark of the Planner (flow backbone, Linear, U-Net width 32).

    python bench/bench_train.py [--steps 6] [--repeats 3] [--encoders gcn gru ...] [--no-sampling]
        [--device auto|cpu|cuda] [--data DIR] [--variants plain bf16 ...] [--sampling-only]
        [--sampling-steps 10 100] [--sampling-variants plain bf16] [--json FILE]

Per encoder: training steps/s at batch 256 on real batches of the default dataset (built if
missing), then sampling time per specification for 1024 samples at 10 and 100 Euler steps
(gcn), each in three variants measured side by side:

- plain: eager fp32 with ATen's Mish (``ABLATE_FUSED_MISH=0``) and torch's default Adam, the
  baseline (in fp32, ``backbones.conv.Conv1d`` is ``nn.Conv1d``'s own computation);
- fused: eager fp32 with the fused Mish of ``backbones/mish.py`` and the Planner's fused Adam;
- bf16: the same under bf16 autocast, where ``backbones.conv.Conv1d`` also takes its
  matrix-product weight gradient: what ``precision: auto`` trains with on a CPU with native
  bf16 (AMX / AVX-512 BF16);
- compiled (training only): bf16 with the network compiled for training steps
  (``trainer.compile=true``, :func:`backbones.networks.compile_for_training`); its first step,
  which compiles, is reported apart (inductor caches compiled code on disk, so after the first
  encoder the others mostly reuse it).

- compiled_fp32 (training only, not in the default set): fp32 with the network compiled.

Each measurement runs in a fresh process so that its peak memory (max RSS; on CUDA also the
peak of allocated GPU memory) is its own. Medians over ``--repeats`` (one run at 100 sampling
steps). ``--device`` (auto: CUDA where available): where the planner and its batches are; on
CUDA every clock reading follows ``torch.cuda.synchronize()``. ``--data``: the dataset to
train and sample from (default: the default dataset, built if missing). ``--variants`` /
``--sampling-variants``: a subset (any set other than the default four prints one row per
measurement). ``--json``: the rows as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ENCODERS = ["gcn", "gru", "transformer", "treelstm", "goal"]


def measure(kind: str, encoder: str, variant: str, steps: int, repeats: int, device_name: str = "auto",
            data: str = "") -> dict:
    """Runs in the child process: one configuration, timings and peak RSS (and GPU memory)."""
    import torch

    from ablate.config import compose
    from ablate.data.generate import DataConfig, run
    from ablate.data.module import STLDataModule, load_dataset
    from ablate.fit import build_planner
    from ablate.planner import adam
    from ablate.solver import resolve_device
    from backbones.networks import compile_for_training
    from encoders import to_device

    device = resolve_device(device_name, "--device")

    def clock() -> float:  # CUDA runs asynchronously: wait for it before reading the clock
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        return time.perf_counter()

    root = Path(data) if data else run(DataConfig(), progress=False)
    planner, _ = build_planner(compose([f"encoder={encoder}", "model.dim=32"]), load_dataset(root)[0]["stats"])
    planner = planner.to(device)
    enc = type(planner.encoder)
    dm = STLDataModule(root, batch_size=256, featurize=enc.featurize, collate=enc.collate)
    dm.setup()
    precision, _, fused_adam, compiled = VARIANTS[variant]
    dtype = torch.bfloat16 if precision == "bf16" else None
    times, first, rows = [], None, 1024
    if kind == "train":
        batch = to_device(next(iter(dm.train_dataloader())), device)
        rows = len(batch["x0"])  # 256, or fewer on a small dataset
        params, lr = planner.parameters(), 1e-4
        optimizer = adam(params, lr) if fused_adam else torch.optim.Adam(params, lr=lr)
        if compiled:
            compile_for_training(planner.backbone)

        def step():
            with torch.autocast(device.type, dtype=dtype, enabled=dtype is not None):
                loss = planner.backbone.loss(planner.rows(batch), planner.batch_condition(batch))
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()

        start = clock()
        step()
        first = clock() - start
        for _ in range(repeats):
            start = clock()
            for _ in range(steps):
                step()
            times.append((clock() - start) / steps)
    else:
        item = dm.datasets["val"][0]
        cond = planner.encoder.to_device(planner.encoder.collate([item["cond"]]), device)
        x0 = planner.normalizer.decode("states", item["x0"])
        planner.eval()
        planner.sample(cond, x0, samples=64, steps=1, dtype=dtype)  # compiles the fused Mish
        for _ in range(repeats):
            start = clock()
            planner.sample(cond, x0, samples=1024, steps=steps, dtype=dtype)
            times.append(clock() - start)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    gpu_mb = torch.cuda.max_memory_allocated(device) / 2**20 if device.type == "cuda" else None
    return {"seconds": statistics.median(times), "peak_mb": peak_mb, "first_step": first, "peak_gpu_mb": gpu_mb,
            "batch": rows,
            "device": torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu"}


# variant -> (precision, ABLATE_FUSED_MISH, the Planner's fused Adam, trainer.compile)
VARIANTS = {"plain": ("fp32", "0", False, False), "fused": ("fp32", "1", True, False),
            "bf16": ("bf16", "1", True, False), "compiled": ("bf16", "1", True, True),
            "compiled_fp32": ("fp32", "1", True, True)}
TRAIN_VARIANTS = ["plain", "fused", "bf16", "compiled"]  # the default set (the table's columns)
SAMPLING_VARIANTS = ["plain", "fused", "bf16"]  # compile_for_training leaves sampling eager
LABELS = {"plain": "eager fp32 (ATen Mish, default Adam)", "fused": "eager fp32 (fused Mish + Adam)",
          "bf16": "eager bf16 autocast", "compiled": "compiled bf16 autocast", "compiled_fp32": "compiled fp32"}


def child(kind: str, target: str, variant: str, common: list[str]) -> dict:
    """One measurement in a fresh process (its own peak memory and Mish setting)."""
    command = [sys.executable, __file__, "--child", kind, target, variant, *common]
    env = {**os.environ, "ABLATE_FUSED_MISH": VARIANTS[variant][1]}
    out = subprocess.run(command, capture_output=True, text=True, env=env)
    if out.returncode != 0:
        sys.stderr.write(out.stderr[-4000:])
        raise SystemExit(f"bench_train: the {kind} {target} {variant} measurement failed (exit {out.returncode})")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=6)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--encoders", nargs="+", default=ENCODERS, choices=ENCODERS)
    parser.add_argument("--no-sampling", action="store_true", help="training steps only")
    parser.add_argument("--sampling-only", action="store_true", help="sampling only")
    parser.add_argument("--variants", nargs="+", default=TRAIN_VARIANTS, choices=sorted(VARIANTS))
    parser.add_argument("--sampling-variants", nargs="+", default=SAMPLING_VARIANTS, choices=SAMPLING_VARIANTS)
    parser.add_argument("--sampling-steps", type=int, nargs="+", default=[10, 100])
    parser.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    parser.add_argument("--data", default="", help="dataset folder (default: the default dataset, built if missing)")
    parser.add_argument("--json", default="", help="write the rows here as JSON")
    parser.add_argument("--child", nargs=3, metavar=("KIND", "ENCODER", "VARIANT"))
    args = parser.parse_args()
    if args.child:
        kind, encoder, variant = args.child
        n = args.steps if kind == "train" else int(encoder.split(":")[1])
        print(json.dumps(measure(kind, encoder.split(":")[0], variant, n, args.repeats, args.device, args.data)))
        return
    common = ["--steps", str(args.steps), "--repeats", str(args.repeats), "--device", args.device, "--data", args.data]
    rows: list[dict] = []

    def record(name: str, value: float, unit: str) -> None:
        rows.append({"measurement": name, "value": value, "unit": unit})
        if args.json:  # after every row: a run stopped part-way keeps what it measured
            Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")

    if args.variants != TRAIN_VARIANTS or args.sampling_only:
        measure_generic(args, common, record)
    else:
        measure_tables(args, common, record)


def measure_generic(args, common: list[str], record) -> None:
    """Any subset of variants: one row per measurement."""
    print(f"| measurement ({args.device}) | s | first step (s) | peak RSS (MB) | peak GPU memory (MB) |")
    print("|---|---|---|---|---|")

    def show(name: str, r: dict) -> None:
        first = "-" if r["first_step"] is None else f"{r['first_step']:.1f}"
        gpu = "-" if r["peak_gpu_mb"] is None else f"{r['peak_gpu_mb']:.0f}"
        print(f"| {name} | {r['seconds']:.4f} | {first} | {r['peak_mb']:.0f} | {gpu} |", flush=True)
        record(f"{name} ({r['device']})", r["seconds"], "s")

    if not args.sampling_only:
        for encoder in args.encoders:
            for v in args.variants:
                r = child("train", encoder, v, common)
                show(f"train step, batch {r['batch']}, {encoder}, {LABELS[v]}", r)
    if args.no_sampling:
        return
    for steps in args.sampling_steps:
        runs = common if steps < 100 or args.device != "cpu" else [*common, "--repeats", "1"]
        for v in args.sampling_variants:
            show(f"sample 1024 trajectories, {steps} Euler steps, gcn, {LABELS[v]}",
                 child("sample", f"gcn:{steps}", v, runs))


def measure_tables(args, common: list[str], record) -> None:
    """The default variants: the two tables of docs/benchmarks.md."""
    print("training, batch 256, flow, U-Net width 32 (4.5M parameters with the gcn encoder); s/step")
    print("| encoder | plain fp32 | fused Mish + Adam fp32 | bf16 + fused + matmul grad | speed-up over plain "
          "| bf16 + compile | speed-up over plain | compiling first step (s) | peak RSS plain / bf16 / compiled (MB) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for encoder in args.encoders:
        r = {v: child("train", encoder, v, common) for v in TRAIN_VARIANTS}
        for v in TRAIN_VARIANTS:
            record(f"train step, batch 256, {encoder}, {LABELS[v]} ({r[v]['device']})", r[v]["seconds"], "s")
        plain = r["plain"]["seconds"]
        print(f"| {encoder} | {plain:.3f} | {r['fused']['seconds']:.3f} | {r['bf16']['seconds']:.3f} | "
              f"{plain / r['bf16']['seconds']:.2f}x | {r['compiled']['seconds']:.3f} | "
              f"{plain / r['compiled']['seconds']:.2f}x | {r['compiled']['first_step']:.0f} | "
              f"{r['plain']['peak_mb']:.0f} / {r['bf16']['peak_mb']:.0f} / {r['compiled']['peak_mb']:.0f} |", flush=True)
    if args.no_sampling:
        return
    print("\nsampling 1024 trajectories for one specification (gcn + flow); seconds")
    print("| Euler steps | plain fp32 | fused Mish fp32 | bf16 + fused | speed-up over plain | peak RSS plain (MB) |")
    print("|---|---|---|---|---|---|")
    for steps in args.sampling_steps:  # 100 steps once each: it takes minutes on a CPU
        runs = common if steps < 100 else [*common, "--repeats", "1"]
        r = {v: child("sample", f"gcn:{steps}", v, runs) for v in SAMPLING_VARIANTS}
        for v in SAMPLING_VARIANTS:
            record(f"sample 1024 trajectories, {steps} Euler steps, gcn, {LABELS[v]} ({r[v]['device']})",
                   r[v]["seconds"], "s")
        print(f"| {steps} | {r['plain']['seconds']:.2f} | {r['fused']['seconds']:.2f} | {r['bf16']['seconds']:.2f} | "
              f"{r['plain']['seconds'] / r['bf16']['seconds']:.2f}x | {r['plain']['peak_mb']:.0f} |")


if __name__ == "__main__":
    main()
