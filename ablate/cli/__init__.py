"""The ``ablate`` command: one subcommand per job; each module registers its own parser."""


from __future__ import annotations

import argparse
import logging
import os
import sys

from ablate import interrupt, quiet, threads
from ablate.cli import config, data, fit, report, runs, stl, sweep

DESCRIPTION = """Experiments on learning-based planning from Signal Temporal Logic specifications:
generate demonstrations (data), train and evaluate an encoder x backbone pairing (fit, eval),
run grids of them (sweep) and draw the report (report). Every setting: ablate config.
Ctrl-C (or SIGTERM) stops a command with one line naming the command that continues it."""


class CLIError(Exception):
    """A user-facing error: printed as one message, no traceback, exit status 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ablate", description=DESCRIPTION,
                                     epilog="ablate COMMAND --help describes each command.")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="keep the libraries' banners, tips and deprecation warnings (wandb, Lightning, "
                        "torch), which are quieted by default")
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
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    quiet.apply(args.verbose)
    with interrupt.handling():
        try:
            threads.apply(threads.configured() if args.threads is None else threads.parse_threads(args.threads, "--threads"))
            return int(args.func(args) or 0)
        except (CLIError, ValueError, OSError) as exc:  # OSError: FileNotFoundError, IsADirectoryError, ...
            if interrupt.received is not None:  # e.g. a worker's broken pipe on the way down: the signal says why
                return _interrupted(argv, args.command)
            if os.environ.get("ABLATE_DEBUG"):
                raise
            print(f"ablate {args.command}: error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            return _interrupted(argv, args.command)
        except SystemExit:  # Lightning's sys.exit(1) after it caught our KeyboardInterrupt
            if interrupt.received is None:
                raise
            return _interrupted(argv, args.command)


def _interrupted(argv: list[str], command: str) -> int:
    """One line naming the command that continues the work; 130 (SIGINT) or 143 (SIGTERM)."""
    print(interrupt.message(argv, command, interrupt.received), file=sys.stderr, flush=True)
    return interrupt.exit_status(interrupt.received)
