"""Ctrl-C (SIGINT) and SIGTERM: one line naming the command that continues the work, exit
130 (SIGINT) or 143 (SIGTERM), as a shell reports a process ended by that signal.

:func:`handling` records the signal and raises :class:`KeyboardInterrupt` in the main
thread. Lightning catches that inside ``trainer.fit`` (it logs "Detected KeyboardInterrupt,
attempting graceful shutdown ..." and calls ``sys.exit(1)``): the recorded signal tells the
CLI that this exit is the interruption, and its shutdown lines are dropped (logging is
turned off once the signal arrives). Everything the commands write is resumable: a fit from
``checkpoints/last.ckpt`` (``run.resume=true``), an evaluation from its
``eval<tag>.partial.json``, a dataset from its first missing shard, a sweep from its
unfinished cells."""

from __future__ import annotations

import contextlib
import logging
import shlex
import signal
from typing import Iterator

SIGNALS = (signal.SIGINT, signal.SIGTERM)
received: int | None = None  # the signal that interrupted this command, once one has


def _record(signum: int, frame) -> None:
    global received
    first = received is None
    received = received or signum
    if first:
        logging.disable(logging.INFO)  # Lightning's shutdown lines; the CLI prints the one that matters
        raise KeyboardInterrupt


@contextlib.contextmanager
def handling() -> Iterator[None]:
    """Record SIGINT and SIGTERM (raising KeyboardInterrupt) while the block runs; the
    previous handlers afterwards. Outside the main thread nothing is installed."""
    global received
    received = None
    logging.getLogger("lightning.pytorch.trainer.connectors.signal_connector").setLevel(logging.WARNING)  # "Received SIGTERM"
    try:
        before = {s: signal.signal(s, _record) for s in SIGNALS}
    except ValueError:  # not the main thread
        before = {}
    try:
        yield
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)
        logging.disable(logging.NOTSET)


def exit_status(signum: int | None) -> int:
    """128 + the signal number: 130 for SIGINT, 143 for SIGTERM."""
    return 128 + (signum or signal.SIGINT)


def continuation(argv: list[str], command: str) -> list[str]:
    """The command line that continues ``ablate <argv>`` after an interruption: a fit with
    ``run.resume=true`` (never ``run.overwrite=true``, which would delete what was trained);
    every other command resumes when rerun as it was."""
    if command != "fit":
        return ["ablate", *argv]
    kept = [a for a in argv if not a.startswith(("run.resume=", "run.overwrite="))]
    return ["ablate", *kept, "run.resume=true"]


def message(argv: list[str], command: str, signum: int | None) -> str:
    name = signal.Signals(signum or signal.SIGINT).name
    return (f"ablate {command}: interrupted ({name}); finished work is kept, continue with: "
            f"{shlex.join(continuation(argv, command))}")
