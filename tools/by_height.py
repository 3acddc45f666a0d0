"""Satisfaction by formula-tree height: does an encoder's deficit grow with nesting depth?

    python tools/by_height.py DATASET RUN [RUN ...] [--template sequential] [--cut 4]

Reads each run's ``eval.csv`` (one row a specification) and the dataset's formulas, and
prints, per run, the satisfied fraction of the chosen template's specifications at tree
height <= ``--cut`` and above it (height: edges from the deepest leaf to the root, as
``ablate.stl.encode.tree``). The default cut is 4, the number of GCN layers: a node of the GCN
sees at most 4 hops of its subtree. A tool like ``bench/``: nothing imports it.
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict
from pathlib import Path

from ablate.data.shards import read_shard
from ablate.stl.encode import tree
from ablate.stl.parser import parse


def formulas(dataset: Path) -> dict[int, str]:
    """spec_index -> formula text, from every shard of ``dataset``."""
    out = {}
    for path in sorted(dataset.glob("shard-*.h5")):
        specs = read_shard(path).specs  # checked against its digest, formulas as text
        out.update(zip(specs["spec_index"].tolist(), specs["formula"].tolist()))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path)
    parser.add_argument("runs", type=Path, nargs="+", help="run folders holding eval.csv")
    parser.add_argument("--template", default="sequential")
    parser.add_argument("--cut", type=int, default=4)
    args = parser.parse_args()
    texts, heights = formulas(args.dataset), {}
    print(f"{args.template} specifications (train and val), satisfied at height <= {args.cut} | > {args.cut}")
    for run in args.runs:
        groups = defaultdict(list)
        with open(run / "eval.csv", newline="") as f:
            for row in csv.DictReader(f):
                if row["template"] != args.template:
                    continue
                spec = int(row["spec"])
                if spec not in heights:
                    heights[spec] = int(tree(parse(texts[spec])).height.max())
                groups[heights[spec] > args.cut].append(row["satisfied"] == "True")
        cells = [f"{sum(v) / len(v):.3f} (n = {len(v)})" if v else "-" for v in (groups[False], groups[True])]
        print(f"{run.name}: {cells[0]} | {cells[1]}")


if __name__ == "__main__":
    main()
