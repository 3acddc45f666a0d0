"""The two protocols on the same trained models (#41's measured answer): each run's val
specifications scored with operands shuffled (its fit's own evaluation, ``eval.csv`` at
``protocol=paper``) and in canonical order (the sweep's ``shuffle_operands=false``
evaluation), under our score (exact robustness of the executed rollout) and the reference's
(``satisfied_paper``). Prints a Markdown table of rates with 95% Wilson intervals, then the
paired differences (shuffled - canonical within a run; each run - the first under each
protocol) with a paired bootstrap interval and McNemar's exact p.

    python tools/protocol_probe.py RUN_GCN RUN_GRU [...]    (e.g. runs/protocol-probe/gcn-s0-*)
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from ablate.results_check import eval_csv_of
from reports.stats import mcnemar_exact, paired_bootstrap, wilson

SCORES = {"ours": "satisfied", "paper": "satisfied_paper"}


def val_outcomes(path: Path, column: str) -> dict[int, bool]:
    """``{spec: satisfied}`` of the val rows of one eval csv."""
    with open(path, newline="") as f:
        return {int(r["spec"]): r[column] == "True" for r in csv.DictReader(f) if r["split"] == "val"}


def protocols(run: Path) -> dict[str, Path]:
    """The run's shuffled (its fit's) and canonical eval csv files, found by the settings each
    results file records, not by its name."""
    found = {}
    for path in sorted(run.glob("results*.json")):
        settings = json.loads(path.read_text()).get("eval", {})
        if settings.get("ood", 0) == 0 and settings.get("checkpoint", "last") == "last":
            found.setdefault("shuffled" if settings.get("shuffle_operands") else "canonical", eval_csv_of(path))
    if set(found) != {"shuffled", "canonical"}:
        raise SystemExit(f"{run}: needs a shuffled and a canonical evaluation of its last weights, has {sorted(found)}")
    return found


def rate(values: list[bool]) -> str:
    low, high = wilson(sum(values), len(values))
    return f"{sum(values) / len(values):.3f} [{low:.2f}, {high:.2f}]"


def difference(x: dict[int, bool], y: dict[int, bool]) -> str:
    """``y - x`` over their common specifications: the difference, its interval, p."""
    common = sorted(set(x) & set(y))
    a, b = [float(x[s]) for s in common], [float(y[s]) for s in common]
    diff, low, high = paired_bootstrap(a, b)
    only_y = sum(1 for s in common if y[s] and not x[s])
    only_x = sum(1 for s in common if x[s] and not y[s])
    return f"{diff:+.3f} [{low:+.3f}, {high:+.3f}] ({only_y} vs {only_x}, p = {mcnemar_exact(only_y, only_x):.2g})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    args = parser.parse_args()
    outcomes = {}
    for run in args.runs:
        name = run.name.split("-s")[0]
        for protocol, path in protocols(run).items():
            for score, column in SCORES.items():
                outcomes[name, protocol, score] = val_outcomes(path, column)
    names = list(dict.fromkeys(k[0] for k in outcomes))
    print("| encoder | score | shuffled (paper) | canonical (ours) | shuffled - canonical (only shuffled vs only canonical) |")
    print("|---|---|---|---|---|")
    for name in names:
        for score in SCORES:
            s, c = outcomes[name, "shuffled", score], outcomes[name, "canonical", score]
            print(f"| {name} | {score} | {rate(list(s.values()))} (n={len(s)}) | {rate(list(c.values()))} "
                  f"(n={len(c)}) | {difference(c, s)} |")
    first = names[0]
    print(f"\n| encoder - {first} | score | shuffled | canonical |")
    print("|---|---|---|---|")
    for name in names[1:]:
        for score in SCORES:
            cells = [difference(outcomes[first, p, score], outcomes[name, p, score]) for p in ("shuffled", "canonical")]
            print(f"| {name} - {first} | {score} | {cells[0]} | {cells[1]} |")


if __name__ == "__main__":
    main()
