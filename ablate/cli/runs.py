"""``ablate runs [ROOT]``: one line per run folder under ROOT; ``--export DEST`` copies their result files."""

from __future__ import annotations

import argparse


def register(subs) -> None:
    p = subs.add_parser("runs", help="list the run folders under a runs root: settings, epochs trained, "
                        "best val loss and satisfaction rates (ablate runs ~/.cache/ablate/runs)")
    p.add_argument("root", nargs="?", default=None,
                   help="runs root, searched recursively for folders holding config.yaml "
                   "(default: $ABLATE_HOME/runs)")
    p.add_argument("--export", default=None, metavar="DEST",
                   help="copy every run's result files (config, results, eval csv, scenes, metrics.csv; "
                   "no checkpoints) to the same places under DEST, e.g. to commit them; ablate report DEST "
                   "then rebuilds the report from them")
    p.add_argument("--diff", nargs=2, default=None, metavar=("A", "B"),
                   help="the settings that differ between the run folders A and B (their config.yaml)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ablate.runs import export, find_runs, format_runs, is_finished, list_runs, runs_root

    if args.diff:
        from ablate.runs import diff_settings, format_diff

        a, b = args.diff
        print(format_diff(a, b, diff_settings(a, b)))
        return 0
    root = runs_root(args.root)
    if args.export:
        written = export(root, args.export)
        folders = find_runs(root)
        finished = sum(map(is_finished, folders))
        print(f"{len(written)} files of {finished} finished runs copied to {args.export} "
              f"({len(folders) - finished} unfinished left out)")
        return 0
    print(format_runs(root, list_runs(root)))
    return 0
