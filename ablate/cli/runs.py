"""``ablate runs [ROOT]``: one line per run folder under ROOT."""

from __future__ import annotations

import argparse


def register(subs) -> None:
    p = subs.add_parser("runs", help="list the run folders under a runs root: settings, epochs trained, "
                        "best val loss and satisfaction rates (ablate runs ~/.cache/ablate/runs)")
    p.add_argument("root", nargs="?", default=None,
                   help="runs root, searched recursively for folders holding config.yaml "
                   "(default: $ABLATE_HOME/runs)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ablate.runs import format_runs, list_runs, runs_root

    root = runs_root(args.root)
    print(format_runs(root, list_runs(root)))
    return 0
