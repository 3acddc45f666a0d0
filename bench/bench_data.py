"""Dataset generation benchmark: specifications solved per second and solve rate per template.

    python bench/bench_data.py [--specs 256] [--envs linear dubins] [--repeats 3]
        [--device auto|cpu|cuda] [--shard-size 64] [--workers 2] [--baseline-specs 32] [--out DIR] [--json FILE]

For each env: the full pipeline (`ablate data`, 64-spec shards solved as one batch, 2 worker
processes) on ``--specs`` specifications, and, as the baseline measured in the same run, the
same solver one task at a time (one spec per solve call, as the reference implementation does)
on the first ``--baseline-specs`` specifications, also with 2 workers. Prints medians over ``--repeats`` runs and the time a
paper-size dataset (40,000 specifications) would take at the measured rate.

``--device`` (auto: CUDA where available) is ``ablate data device=``, ``--shard-size`` and
``--workers`` its settings (on a GPU: ``--device cuda --shard-size 512 --workers 1``);
``--baseline-specs 0`` leaves the one-task-per-call baseline out; ``--out DIR`` keeps the first
repeat's dataset of the first env there (``DIR`` then holds a dataset other commands can read);
``--json``: the rates as JSON.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from ablate.data.generate import DataConfig, run
from ablate.data.shards import MANIFEST, read_json
from ablate.stl.templates import TEMPLATES


def timed_run(config: DataConfig) -> tuple[float, dict]:
    start = time.perf_counter()
    root = run(config, progress=False)
    return time.perf_counter() - start, read_json(Path(root) / MANIFEST)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--specs", type=int, default=256)
    parser.add_argument("--baseline-specs", type=int, default=32)
    parser.add_argument("--envs", nargs="+", default=["linear", "dubins"])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    parser.add_argument("--shard-size", type=int, default=DataConfig.shard_size)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="", help="keep the first dataset here")
    parser.add_argument("--json", default="", help="write the rates here as JSON")
    args = parser.parse_args()
    from ablate.solver import resolve_device

    device = resolve_device(args.device, "--device")  # cuda without CUDA: refused before any work
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for env in args.envs:
            batched, one_by_one = [], []
            totals = {t: {"specs": 0, "solved": 0, "demos": 0} for t in TEMPLATES}
            for r in range(args.repeats):
                cfg = DataConfig(env=env, n_specs=args.specs, workers=args.workers, seed=r, out=f"{tmp}/{env}-{r}",
                                 shard_size=args.shard_size, device=args.device)
                seconds, manifest = timed_run(cfg)
                batched.append(args.specs / seconds)
                if args.out and r == 0 and env == args.envs[0]:
                    shutil.copytree(cfg.out, args.out)
                for name, row in manifest["templates"].items():
                    for key in totals[name]:
                        totals[name][key] += row[key]
                if args.baseline_specs:
                    base = DataConfig(env=env, n_specs=args.baseline_specs, shard_size=1, workers=args.workers,
                                      seed=r, out=f"{tmp}/{env}-single-{r}", device=args.device)
                    seconds, _ = timed_run(base)
                    one_by_one.append(args.baseline_specs / seconds)
            rate = statistics.median(batched)
            base_rate = statistics.median(one_by_one) if one_by_one else None
            rows.append({"measurement": f"ablate data {env}, {args.specs} specs, shards of {args.shard_size}, "
                         f"{args.workers} workers ({device.type})", "value": rate, "unit": "spec/s"})
            print(f"\n{env}: {args.specs} specs x {args.repeats} seeds, shards of {args.shard_size}, "
                  f"{args.workers} workers, {device.type}, medians")
            print("| template | specs | solved | solve rate | demos |")
            print("|---|---|---|---|---|")
            for name in TEMPLATES:
                t = totals[name]
                print(f"| {name} | {t['specs']} | {t['solved']} | {t['solved'] / t['specs']:.2f} | {t['demos']} |")
            if base_rate is None:
                print(f"batched pipeline: {rate:.2f} specs/s")
            else:
                print(f"batched pipeline: {rate:.2f} specs/s; one task per solve call: "
                      f"{base_rate:.2f} specs/s; ratio {rate / base_rate:.2f}x")
            print(f"40,000 specs at {rate:.2f} specs/s: {40000 / rate / 3600:.2f} h")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
