"""Interrupted evaluations resume where they stopped.

While :func:`ablate.evaluate.evaluate` runs, the rows so far and the state of the torch
generator that samples plans (and of a numpy stream where the caller has one; the evaluated
formulas have their own streams per specification) are written to ``eval<tag>.partial.json``
beside the results, atomically, at most every ``every`` seconds. A rerun with the same key
(settings, specifications and, for a trained run, a digest of its weights) loads them and goes on, so its rows are those of an
uninterrupted run (``seconds`` aside). A partial file under another key, or unreadable, is set
aside (renamed ``.stale``), never mixed in. The file is removed once
the results are written."""

from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ablate.data.shards import write_json

log = logging.getLogger(__name__)


ROW_KEYS = ("spec", "split", "satisfied", "best_rho")  # what every saved row must have


def check_rows(rows, specs) -> None:
    """Raise ValueError unless ``rows`` are rows of the first ``len(rows)`` of ``specs``
    (``[[split, index], ...]``), in order, each with :data:`ROW_KEYS`."""
    if not isinstance(rows, list) or (specs is not None and len(rows) > len(specs)):
        raise ValueError(f"{len(rows) if isinstance(rows, list) else 'no'} rows for {len(specs or [])} specifications")
    for i, row in enumerate(rows):
        if not isinstance(row, dict) or any(k not in row for k in ROW_KEYS):
            raise ValueError(f"row {i} is malformed (it needs {', '.join(ROW_KEYS)})")
        if specs is not None and [row["split"], row["spec"]] != list(specs[i]):
            raise ValueError(f"row {i} is of {row['split']} {row['spec']}, not of {specs[i][0]} {specs[i][1]}")


def partial_path(folder: Path, tag: str = "") -> Path:
    """``eval<tag>.partial.json`` in ``folder``: where the evaluation tagged ``tag`` keeps its progress."""
    return Path(folder) / f"eval{tag}.partial.json"


@dataclass
class EvalProgress:
    """Progress of one evaluation: ``key`` (JSON-able: settings and specifications) must match
    for saved rows to be reused."""

    path: Path
    key: dict
    every: float = 30.0
    _last: float = field(default=0.0, init=False)

    def load(self, generator: torch.Generator, rng: np.random.Generator | None = None) -> list[dict]:
        """The rows saved by an earlier run with this key (restoring the streams to where it
        stopped), or [] when there are none."""
        if not self.path.exists():
            return []
        try:
            saved = json.loads(self.path.read_text())
            if saved["key"] != json.loads(json.dumps(self.key)):
                raise ValueError("other settings")
            rows = saved["rows"]
            check_rows(rows, self.key.get("specs"))  # before either stream is touched
            state = torch.tensor(list(bytes.fromhex(saved["torch_state"])), dtype=torch.uint8)
            generator.set_state(state)
            if rng is not None:
                rng.bit_generator.state = saved["numpy_state"]
        except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
            stale = self.path.with_name(self.path.name + ".stale")
            os.replace(self.path, stale)
            log.warning("%s: not resumed (%s); set aside as %s, evaluating from the start", self.path, exc, stale.name)
            return []
        log.info("%s: resuming after %d specifications", self.path, len(rows))
        self._last = time.monotonic()
        return rows

    def save(self, rows: list[dict], generator: torch.Generator, rng: np.random.Generator | None = None) -> None:
        """Write the rows so far and the streams' states, if ``every`` seconds have passed."""
        if time.monotonic() - self._last < self.every:
            return
        write_json(self.path, {"key": self.key, "rows": rows,
                               "torch_state": bytes(generator.get_state().tolist()).hex(),
                               "numpy_state": None if rng is None else rng.bit_generator.state})
        self._last = time.monotonic()

    def clear(self) -> None:
        self.path.unlink(missing_ok=True)
