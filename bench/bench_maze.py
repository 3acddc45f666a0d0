"""Maze demonstration benchmark: specifications solved per second and solve rate per template.

    python bench/bench_maze.py [--specs 256] [--workers 2] [--repeats 3] [--ant-specs 8]

PointMaze: the full pipeline (`ablate data env=pointmaze`: A* tours, the PD controller in
MuJoCo, window calibration, exact verification, HDF5 shards) on ``--specs`` specifications
with ``--workers`` processes, medians over ``--repeats`` seeds, and the time a paper-size
dataset (40,000 specifications) would take at that rate. AntMaze (when ``envs.ant_control``
is there): the same pipeline on ``--ant-specs`` specifications in one process, demonstrations
per second and solve rate (``--ant-specs 0`` skips it).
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


def template_table(totals: dict) -> str:
    lines = ["| template | specs | solved | solve rate | demos |", "|---|---|---|---|---|"]
    for name in TEMPLATES:
        t = totals[name]
        rate = t["solved"] / max(t["specs"], 1)
        lines.append(f"| {name} | {t['specs']} | {t['solved']} | {rate:.2f} | {t['demos']} |")
    return "\n".join(lines)


def bench(env: str, specs: int, workers: int, repeats: int, tmp: str, shard_size: int = 64) -> None:
    rates, demo_rates = [], []
    totals = {t: {"specs": 0, "solved": 0, "demos": 0} for t in TEMPLATES}
    for r in range(repeats):
        cfg = DataConfig(env=env, n_specs=specs, workers=workers, seed=r, shard_size=shard_size,
                         out=f"{tmp}/{env}-{r}")
        seconds, manifest = timed_run(cfg)
        rates.append(specs / seconds)
        demos = sum(row["demos"] for row in manifest["templates"].values())
        demo_rates.append(demos / seconds)
        for name, row in manifest["templates"].items():
            for key in totals[name]:
                totals[name][key] += row[key]
    rate = statistics.median(rates)
    print(f"\n{env}: {specs} specs x {repeats} seeds, {workers} workers, medians")
    print(template_table(totals))
    print(f"{rate:.2f} specs/s, {statistics.median(demo_rates):.2f} kept demos/s "
          f"(runs: {', '.join(f'{x:.2f}' for x in rates)} specs/s)")
    print(f"40,000 specs at {rate:.2f} specs/s: {40000 / rate / 3600:.2f} h")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--specs", type=int, default=256)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--ant-specs", type=int, default=8)
    parser.add_argument("--ant-repeats", type=int, default=1)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        bench("pointmaze", args.specs, args.workers, args.repeats, tmp)
        if args.ant_specs:
            bench("antmaze", args.ant_specs, 1, args.ant_repeats, tmp, shard_size=4)


if __name__ == "__main__":
    main()
