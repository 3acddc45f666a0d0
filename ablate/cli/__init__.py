"""The ``ablate`` command: one subcommand per job; each module registers its own parser."""

from __future__ import annotations

import argparse
import logging
import os
import sys

from ablate import threads
from ablate.cli import config, data, fit, report, runs, stl, sweep


class CLIError(Exception):
    """A user-facing error: printed as one message, no traceback, exit status 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ablate", description=__doc__)
    parser.add_argument("--threads", default=None, metavar="N",
                        help="torch threads of this command: auto (default: the cores this process may use, "
                        "from its CPU affinity and cgroup quota; $ABLATE_THREADS where set) or N; "
                        "ablate sweep --workers K gives each worker its share")
    subs = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    stl.register(subs)
    data.register(subs)
    config.register(subs)
    fit.register(subs)
    fit.register_plan(subs)
    fit.register_compare(subs)
    report.register(subs)
    sweep.register(subs)
    runs.register(subs)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand. User errors print one line (set ABLATE_DEBUG=1 for a traceback)."""
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    logging.getLogger("lightning").propagate = False  # it has its own handler: print its lines once
    args = build_parser().parse_args(argv)
    try:
        threads.apply(threads.configured() if args.threads is None else threads.parse_threads(args.threads, "--threads"))
        return int(args.func(args) or 0)
    except (CLIError, ValueError, OSError) as exc:  # OSError: FileNotFoundError, IsADirectoryError, ...
        if os.environ.get("ABLATE_DEBUG"):
            raise
        print(f"ablate {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ablate {args.command}: interrupted; finished work is kept, rerun the same "
              "command to resume", file=sys.stderr)
        return 130
