"""``ablate sweep FILE [--dry-run] [--executor local|submitit] [--workers N] [--root DIR]``."""

from __future__ import annotations

import argparse


def register(subs) -> None:
    p = subs.add_parser("sweep", help="run a grid of experiments, resumably "
                        "(ablate sweep sweeps/ood.yaml --workers 2; --dry-run checks and lists the cells)",
                        description="Run a grid of experiments, resumably. Every cell's settings and every "
                        "evaluation's are composed first, as its run will compose them (ablate config shows "
                        "the keys): a cell with an unknown choice, a misspelt key or an out-of-range value "
                        "refuses the whole sweep, before anything runs or any folder is made.")
    p.add_argument("file", help="sweep file (YAML): fixed overrides, grid, zip, exclude, seeds, eval grid; "
                   "a shipped one by its name from any folder (smoke, sweeps/smoke.yaml), a file here of "
                   "that name first")
    p.add_argument("--dry-run", action="store_true",
                   help="check every cell's settings, list the cells, their status and minutes (measured on "
                   "finished cells, estimated for the others from them), run nothing")
    p.add_argument("--executor", choices=["local", "submitit"], help="default: the file's executor.name, else local")
    p.add_argument("--workers", type=int, help="local: cells at a time (one GPU each when there are GPUs)")
    p.add_argument("--cluster", help="submitit: slurm (default when available), local or debug")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override for every cell, after the file's fixed ones (e.g. --set scale=paper)")
    p.add_argument("--root", help="runs root (default: $ABLATE_HOME/runs)")
    p.add_argument("--only", action="append", default=[], metavar="PATTERN",
                   help="run (or list) only the cells whose label or id matches this shell pattern, "
                   "e.g. --only '*-s0' for seed 0 of every cell; repeatable")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ablate.sweep.run import dry_run, run_sweep

    if args.dry_run:
        print(dry_run(args.file, args.root, args.set, args.only))
        return 0
    summary, failed = run_sweep(args.file, args.root, args.executor, args.workers, args.cluster, args.set,
                                patterns=args.only)
    print(summary)
    return 1 if failed else 0
