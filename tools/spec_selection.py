"""Where an evaluation over every specification (``eval.specs=all``) loses: its rate split by
what the data generator's solver did for each specification.

    python tools/spec_selection.py RUN/eval-splitval-specsall.csv DATASET

Groups: the generator kept a demonstration from the specification's own start (the start
``eval.specs=all`` uses); it kept demonstrations from other starts only (``eval.specs=solved``
then evaluates from the best of those); it kept none (``solved`` leaves the specification
out). The generator stops a specification once ``demos_per_spec`` starts are solved, so "other
starts only" does not mean the own start is unsolvable. A tool like ``bench/``: nothing
imports it.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from ablate.data.shards import load_dataset
from reports.stats import wilson

GROUPS = ("own start solved", "other starts only", "none solved")


def groups(rows: list[dict], demos: dict) -> dict[str, list[bool]]:
    """Each row's ``satisfied``, by what the generator solved for its specification."""
    own = set(demos["spec_index"][demos["start"] == 0].tolist())
    solved = set(demos["spec_index"].tolist())
    out: dict[str, list[bool]] = {g: [] for g in GROUPS}
    for r in rows:
        spec = int(r["spec"])
        group = GROUPS[0] if spec in own else GROUPS[1] if spec in solved else GROUPS[2]
        out[group].append(r["satisfied"] == "True")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("eval_csv", type=Path)
    parser.add_argument("dataset", type=Path)
    args = parser.parse_args()
    _, _, demos = load_dataset(args.dataset)
    with open(args.eval_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    print(f"{'group':<18} {'specs':>6} {'satisfied':>10}  95% CI")
    for name, sat in [*groups(rows, demos).items(), ("all", [r["satisfied"] == "True" for r in rows])]:
        if sat:
            low, high = wilson(int(np.sum(sat)), len(sat))
            print(f"{name:<18} {len(sat):>6} {np.mean(sat):>10.3f}  [{low:.2f}, {high:.2f}]")


if __name__ == "__main__":
    main()
