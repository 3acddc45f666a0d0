"""Progress people can see: a bar on a terminal, one plain line per step of work in a log file
(a sweep cell's ``log.txt``, ``nohup``, SLURM), where a bar would print nothing for an hour."""

from __future__ import annotations

import logging
import sys
import time
from typing import Iterable, Iterator, TypeVar

from tqdm import tqdm

log = logging.getLogger("ablate.progress")
T = TypeVar("T")


def on_terminal() -> bool:
    """Whether stderr (where progress goes) is a terminal."""
    return sys.stderr.isatty()


def duration(seconds: float) -> str:
    """``75`` -> ``1m15s``; ``4000`` -> ``1h06m``."""
    seconds = max(0, int(round(seconds)))
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"


def tracked(items: Iterable[T], total: int, what: str, unit: str, enabled: bool = True) -> Iterator[T]:
    """``items`` with progress: a tqdm bar on a terminal, else a line at about every tenth of
    the work (``eval flow: 32/128 specs, 0.71 s/spec, elapsed 23s, eta 1m08s``)."""
    if not enabled:
        yield from items
        return
    if on_terminal():
        yield from tqdm(items, total=total, desc=what, unit=unit)
        return
    start, every = time.perf_counter(), max(1, total // 10)
    for done, item in enumerate(items, 1):
        yield item
        if done % every == 0 or done == total:
            elapsed = time.perf_counter() - start
            per = elapsed / done
            log.info("%s: %d/%d %ss, %.2f s/%s, elapsed %s, eta %s", what, done, total, unit, per, unit,
                     duration(elapsed), duration(per * (total - done)))


def epoch_lines():
    """A Lightning callback: one line per training epoch (epoch, step, train and val loss,
    elapsed, ETA), for output that is not a terminal."""
    from lightning.pytorch.callbacks import Callback

    class EpochLines(Callback):
        def on_train_start(self, trainer, pl_module) -> None:
            self.start, self.first = time.perf_counter(), trainer.current_epoch

        def on_train_epoch_end(self, trainer, pl_module) -> None:
            if not trainer.is_global_zero:
                return
            done, total = trainer.current_epoch + 1, trainer.max_epochs
            elapsed = time.perf_counter() - self.start
            eta = elapsed / max(1, done - self.first) * max(0, total - done)
            metrics = trainer.callback_metrics
            losses = [f"{name} {float(metrics[key]):.4f}" for name, key in (("loss", "train/loss"), ("val", "val/loss"))
                      if key in metrics]
            log.info("epoch %d/%d  step %d  %s  elapsed %s  eta %s", done, total, trainer.global_step,
                     "  ".join(losses), duration(elapsed), duration(eta))

    return EpochLines()


class Counter:
    """Progress of work that arrives in pieces of uneven size (``update(n)``): a tqdm bar on a
    terminal, else a line at about every tenth of the work left at the start
    (``ablate data linear: 640/2000 specs, 9.8 specs/s, elapsed 1m05s, eta 2m19s``)."""

    def __init__(self, total: int, what: str, unit: str, initial: int = 0, enabled: bool = True) -> None:
        self.total, self.what, self.unit, self.done, self.enabled = total, what, unit, initial, enabled
        self.bar = tqdm(total=total, initial=initial, desc=what, unit=unit) if enabled and on_terminal() else None
        self.start, self.first = time.perf_counter(), initial
        self.every, self.next = max(1, (total - initial) // 10), initial + max(1, (total - initial) // 10)

    def update(self, n: int) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        elif self.enabled and (self.done >= self.next or self.done >= self.total):
            while self.next <= self.done:
                self.next += self.every
            elapsed = time.perf_counter() - self.start
            rate = (self.done - self.first) / elapsed if elapsed > 0 else 0.0
            eta = (self.total - self.done) / rate if rate > 0 else 0.0
            log.info("%s: %d/%d %ss, %.1f %ss/s, elapsed %s, eta %s", self.what, self.done, self.total, self.unit,
                     rate, self.unit, duration(elapsed), duration(eta))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
