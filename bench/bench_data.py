"""Dataset generation benchmark: specifications solved per second and solve rate per template.

    python bench/bench_data.py [--specs 256] [--envs linear dubins] [--repeats 3]

For each env: the full pipeline (`ablate data`, 64-spec shards solved as one batch, 2 worker
processes) on ``--specs`` specifications, and, as the baseline measured in the same run, the
same solver one task at a time (one spec per solve call, as the reference implementation does)
on the first ``--baseline-specs`` specifications, also with 2 workers. Prints medians over ``--repeats`` runs and the time a
paper-size dataset (40,000 specifications) would take at the measured rate.
"""

from __future__ import annotations

import argparse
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
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for env in args.envs:
            batched, one_by_one = [], []
            totals = {t: {"specs": 0, "solved": 0, "demos": 0} for t in TEMPLATES}
            for r in range(args.repeats):
                cfg = DataConfig(env=env, n_specs=args.specs, workers=2, seed=r, out=f"{tmp}/{env}-{r}")
                seconds, manifest = timed_run(cfg)
                batched.append(args.specs / seconds)
                for name, row in manifest["templates"].items():
                    for key in totals[name]:
                        totals[name][key] += row[key]
                base = DataConfig(env=env, n_specs=args.baseline_specs, shard_size=1, workers=2,
                                  seed=r, out=f"{tmp}/{env}-single-{r}")
                seconds, _ = timed_run(base)
                one_by_one.append(args.baseline_specs / seconds)
            rate, base_rate = statistics.median(batched), statistics.median(one_by_one)
            print(f"\n{env}: {args.specs} specs x {args.repeats} seeds, 2 workers, medians")
            print("| template | specs | solved | solve rate | demos |")
            print("|---|---|---|---|---|")
            for name in TEMPLATES:
                t = totals[name]
                print(f"| {name} | {t['specs']} | {t['solved']} | {t['solved'] / t['specs']:.2f} | {t['demos']} |")
            print(f"batched pipeline: {rate:.2f} specs/s; one task per solve call: "
                  f"{base_rate:.2f} specs/s; ratio {rate / base_rate:.2f}x")
            print(f"40,000 specs at {rate:.2f} specs/s: {40000 / rate / 3600:.2f} h")


if __name__ == "__main__":
    main()
