"""One writer per folder: an exclusive ``flock`` on a lock file inside it.

The kernel releases the lock when its process ends, even by ``kill -9``, so a leftover lock
file never blocks; the file records who holds it (pid, host, command, since) for the message
that refuses a second writer and for ``ablate runs``. The lock file is removed on release.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import sys
import time
from pathlib import Path
from typing import Iterator


class FolderBusy(ValueError):
    """Another live process holds the folder's lock."""

    def __init__(self, message: str, holder: dict):
        super().__init__(message)
        self.holder = holder


def _read_holder(path: Path) -> dict:
    try:
        info = json.loads(Path(path).read_text() or "{}")
    except (OSError, ValueError):
        return {}
    return info if isinstance(info, dict) else {}


def describe(holder: dict) -> str:
    """``pid 123 on host (ablate fit ..., since 2026-12-22 01:50:00 UTC)``, or what is known."""
    since = holder.get("since")
    when = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(since)) if isinstance(since, (int, float)) else "?"
    return f"pid {holder.get('pid', '?')} on {holder.get('host', '?')} ({holder.get('command', '?')}, since {when})"


def holder(path: Path) -> dict | None:
    """Who holds the lock file ``path`` now (a live process), else None. Takes no lock that
    outlives the call."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _read_holder(path) or {"pid": "?"}
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


@contextlib.contextmanager
def hold(path: Path, refusal: str, wait: bool = False, on_wait=None) -> Iterator[Path]:
    """Hold the lock file ``path`` exclusively while the block runs. If a live process holds
    it: wait (``wait``; ``on_wait()`` is called once first) or raise :class:`FolderBusy` with
    ``refusal`` and the holder's description."""
    path = Path(path)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if not wait:
                os.close(fd)
                info = _read_holder(path)
                raise FolderBusy(f"{refusal}: {describe(info)} holds the lock {path}", info) from None
            if on_wait is not None:
                on_wait()
            fcntl.flock(fd, fcntl.LOCK_EX)
        try:  # the last holder may have removed the file between our open and our lock
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    info = {"pid": os.getpid(), "host": socket.gethostname(), "since": time.time(),
            "command": " ".join(["ablate", *sys.argv[1:]])[:500]}
    os.ftruncate(fd, 0)
    os.write(fd, json.dumps(info).encode())
    try:
        yield path
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
        os.close(fd)
