"""``ablate report [RUNS_ROOT] [--out DIR]``: the tidy table, the paper's figures and report.md."""

from __future__ import annotations

import argparse


def register(subs) -> None:
    p = subs.add_parser("report", help="rebuild figures and tables from run results "
                        "(ablate report ~/.cache/ablate/runs --out report/)")
    p.add_argument("root", nargs="?", default=None,
                   help="runs root, searched recursively for results*.json (default: $ABLATE_HOME/runs)")
    p.add_argument("--out", default=None, help="output folder (default: <runs root>/../report)")
    p.add_argument("--scenes", default=None, metavar="PATH",
                   help="scenes file (or a run folder holding one) for the example scenes figure "
                   "(default: the newest scenes*.json under the runs root; make one with "
                   "ablate eval run=DIR scenes=8)")
    p.add_argument("--no-scenes", action="store_true", help="skip the example scenes figure")
    p.add_argument("--scale", default=None, metavar="NAME",
                   help="keep only runs of this scale (and the classical methods) in the figures and the "
                   "paired table (default: each figure's largest scale; scales are never mixed)")
    p.add_argument("--analysis", default=None, metavar="FILE",
                   help="the declared comparisons: families, primary endpoint, equivalence margins "
                   "(default: <runs root>/analysis.yaml where present; reports/analysis.py says the format)")
    p.set_defaults(func=run_report)


def run_report(args: argparse.Namespace) -> int:
    from reports.build import build

    built = build(args.root, args.out, scenes_file=args.scenes, scenes=not args.no_scenes, scale=args.scale,
                  analysis_file=args.analysis)
    for path in built.table:
        print(f"table: {path}")
    for d in built.figures:
        if d.paths is None:
            print(f"skipped figure {d.name}: {d.reason}")
        else:
            for path in d.paths:
                print(f"figure: {path}")
    for problem in built.problems:
        print(f"unreadable: {problem}")
    print(f"report: {built.report}")
    return 0
