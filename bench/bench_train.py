"""Training and sampling benchmark of the Planner (flow backbone, Linear, U-Net width 32).

    python bench/bench_train.py [--steps 6] [--repeats 3] [--encoders gcn gru ...] [--no-sampling]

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

Each measurement runs in a fresh process so that its peak memory (max RSS) is its own.
Medians over ``--repeats`` (one run at 100 sampling steps).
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

ENCODERS = ["gcn", "gru", "transformer", "treelstm", "goal"]


def measure(kind: str, encoder: str, variant: str, steps: int, repeats: int) -> dict:
    """Runs in the child process: one configuration, timings and peak RSS."""
    import torch

    from ablate.config import compose
    from ablate.data.generate import DataConfig, run
    from ablate.data.module import STLDataModule, load_dataset
    from ablate.fit import build_planner
    from ablate.planner import adam
    from backbones.networks import compile_for_training

    root = run(DataConfig(), progress=False)
    planner, _ = build_planner(compose([f"encoder={encoder}", "model.dim=32"]), load_dataset(root)[0]["stats"])
    enc = type(planner.encoder)
    dm = STLDataModule(root, batch_size=256, featurize=enc.featurize, collate=enc.collate)
    dm.setup()
    precision, _, fused_adam, compiled = VARIANTS[variant]
    dtype = torch.bfloat16 if precision == "bf16" else None
    times, first = [], None
    if kind == "train":
        batch = next(iter(dm.train_dataloader()))
        params, lr = planner.parameters(), 1e-4
        optimizer = adam(params, lr) if fused_adam else torch.optim.Adam(params, lr=lr)
        if compiled:
            compile_for_training(planner.backbone)

        def step():
            with torch.autocast("cpu", dtype=dtype, enabled=dtype is not None):
                loss = planner.backbone.loss(planner.rows(batch), planner.condition(batch["cond"], batch["x0"]))
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()

        start = time.perf_counter()
        step()
        first = time.perf_counter() - start
        for _ in range(repeats):
            start = time.perf_counter()
            for _ in range(steps):
                step()
            times.append((time.perf_counter() - start) / steps)
    else:
        item = dm.datasets["val"][0]
        cond = planner.encoder.collate([item["cond"]])
        x0 = planner.normalizer.decode("states", item["x0"])
        planner.eval()
        planner.sample(cond, x0, samples=64, steps=1, dtype=dtype)  # compiles the fused Mish
        for _ in range(repeats):
            start = time.perf_counter()
            planner.sample(cond, x0, samples=1024, steps=steps, dtype=dtype)
            times.append(time.perf_counter() - start)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"seconds": statistics.median(times), "peak_mb": peak_mb, "first_step": first}


# variant -> (precision, ABLATE_FUSED_MISH, the Planner's fused Adam, trainer.compile)
VARIANTS = {"plain": ("fp32", "0", False, False), "fused": ("fp32", "1", True, False),
            "bf16": ("bf16", "1", True, False), "compiled": ("bf16", "1", True, True)}
SAMPLING_VARIANTS = ["plain", "fused", "bf16"]  # compile_for_training leaves sampling eager


def child(kind: str, target: str, variant: str, common: list[str]) -> dict:
    """One measurement in a fresh process (its own peak memory and Mish setting)."""
    command = [sys.executable, __file__, "--child", kind, target, variant, *common]
    env = {**os.environ, "ABLATE_FUSED_MISH": VARIANTS[variant][1]}
    out = subprocess.run(command, capture_output=True, text=True, check=True, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=6)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--encoders", nargs="+", default=ENCODERS, choices=ENCODERS)
    parser.add_argument("--no-sampling", action="store_true", help="training steps only")
    parser.add_argument("--child", nargs=3, metavar=("KIND", "ENCODER", "VARIANT"))
    args = parser.parse_args()
    if args.child:
        kind, encoder, variant = args.child
        n = args.steps if kind == "train" else int(encoder.split(":")[1])
        print(json.dumps(measure(kind, encoder.split(":")[0], variant, n, args.repeats)))
        return
    common = ["--steps", str(args.steps), "--repeats", str(args.repeats)]
    print("training, batch 256, flow, U-Net width 32 (4.5M parameters with the gcn encoder); s/step")
    print("| encoder | plain fp32 | fused Mish + Adam fp32 | bf16 + fused + matmul grad | speed-up over plain "
          "| bf16 + compile | speed-up over plain | compiling first step (s) | peak RSS plain / bf16 / compiled (MB) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for encoder in args.encoders:
        r = {v: child("train", encoder, v, common) for v in VARIANTS}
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
    for steps in (10, 100):  # 100 steps once each: it takes minutes on a CPU
        runs = common if steps == 10 else ["--repeats", "1"]
        r = {v: child("sample", f"gcn:{steps}", v, runs) for v in SAMPLING_VARIANTS}
        print(f"| {steps} | {r['plain']['seconds']:.2f} | {r['fused']['seconds']:.2f} | {r['bf16']['seconds']:.2f} | "
              f"{r['plain']['seconds'] / r['bf16']['seconds']:.2f}x | {r['plain']['peak_mb']:.0f} |")


if __name__ == "__main__":
    main()
