"""Learning curves: the train and val loss per epoch of each trained run, read from the
``logs/metrics.csv`` that ``ablate fit`` writes into its run folder (Lightning's CSVLogger:
columns ``epoch``, ``step``, ``train/loss``, ``val/loss``, ...).

The file is read leniently: rows without an epoch (or with one that is not a number) are
skipped, as are empty, non-numeric and non-finite losses; a file that cannot be read at all
counts as absent. A split's loss of an epoch is the mean of its finite values in that epoch
(``train/loss`` is logged every few steps, ``val/loss`` once per validation);
``<split>/loss_epoch`` is preferred where Lightning wrote one.
"""

from __future__ import annotations

import csv
import math
import re
import statistics
from pathlib import Path

from reports.views import env_key

METRICS = Path("logs") / "metrics.csv"
COLUMNS = {"train": ("train/loss_epoch", "train/loss"), "val": ("val/loss_epoch", "val/loss")}  # preferred first


def _number(text) -> float | None:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def read_losses(path: Path) -> dict[str, dict[int, float]]:
    """``{"train": {epoch: loss}, "val": {epoch: loss}}`` from one metrics.csv, epochs counted
    from 1 as the progress lines and ``epoch-NNNN`` snapshots count them (Lightning's column
    counts from 0); sorted; a split without a finite loss is absent; ``{}`` for a missing or
    unreadable file."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error):
        return {}
    out: dict[str, dict[int, float]] = {}
    for split, names in COLUMNS.items():
        for name in names:
            values: dict[int, list[float]] = {}
            for row in rows:
                epoch, value = _number(row.get("epoch")), _number(row.get(name))
                if epoch is None or value is None or epoch < 0 or epoch != int(epoch):
                    continue
                values.setdefault(int(epoch) + 1, []).append(value)
            if values:
                out[split] = {e: statistics.fmean(v) for e, v in sorted(values.items())}
                break
    return out


def train_label(label: str) -> str:
    """The label of what a run trained: its evaluation settings (``(N steps)``, ``+ refine (K)``,
    ``@epoch-NNNN``) dropped."""
    label = re.sub(r" @\S+$", "", label)
    return re.sub(r" \+ refine \(\d+\)", "", re.sub(r" \(\d+ steps\)", "", label))


def group_name(row: dict) -> str:
    """The sweep a run belongs to, else the folder its run folder is in."""
    return row.get("sweep") or Path(row["run_dir"]).parent.name


def runs(rows: list[dict]) -> list[dict]:
    """One record per trained run of the rows (``encoder`` set) that has a metrics.csv: group
    (sweep), env, label, seed, scale, run folder, ``train`` and ``val`` ({epoch: loss}, maybe
    empty), ordered by group, env, label and seed."""
    first: dict[str, dict] = {}
    for r in rows:
        if r.get("encoder") and r["run_dir"] not in first:
            first[r["run_dir"]] = r
    out = []
    for run_dir, r in first.items():
        path = Path(run_dir) / METRICS
        if not path.is_file():
            continue
        losses = read_losses(path)
        out.append({"group": group_name(r), "env": r["env"], "label": train_label(r["label"]), "seed": r.get("seed"),
                    "scale": r.get("scale") or "", "run": Path(run_dir).name, "run_dir": run_dir,
                    "backbone": r.get("backbone") or "",
                    "train": losses.get("train", {}), "val": losses.get("val", {})})
    return sorted(out, key=lambda c: (c["group"], env_key(c["env"]), c["label"],
                                      c["seed"] if c["seed"] is not None else -1, c["run"]))


SNAPSHOT = re.compile(r"epoch-(\d+)")


def satisfaction(rows: list[dict]) -> list[dict]:
    """Satisfaction against epochs trained, for each trained run with evaluations of its
    learning-curve snapshots (``ablate eval run=DIR checkpoint=epoch-NNNN``): one record per run
    with group, env, label (less ``@epoch-NNNN``), seed, run and, per split, ``{epoch: (rate,
    interval, trials)}``. A snapshot's epoch is in its name; the final weights' (``last``) is
    the run's highest epoch in ``logs/metrics.csv`` (counted from 1). Only evaluations at the
    snapshots' sampling settings (their most common ODE steps and samples) without OOD or
    refinement are counted."""
    chosen = [r for r in rows if r.get("encoder") and r["metric"] == "satisfaction" and not r.get("ood")
              and not r.get("refine_steps")]
    by_run: dict[str, list[dict]] = {}
    for r in chosen:
        by_run.setdefault(r["run_dir"], []).append(r)
    out = []
    for run_dir, part in by_run.items():
        snaps = [r for r in part if SNAPSHOT.fullmatch(r.get("checkpoint") or "")]
        if not snaps:
            continue
        settings = statistics.mode((r.get("ode_steps"), r.get("samples")) for r in snaps)
        losses = read_losses(Path(run_dir) / METRICS)
        last = max((max(v) for v in losses.values() if v), default=None)
        series: dict[str, dict[int, tuple]] = {}
        for r in part:
            if (r.get("ode_steps"), r.get("samples")) != settings:
                continue
            match = SNAPSHOT.fullmatch(r.get("checkpoint") or "")
            epoch = int(match.group(1)) if match else (last if last is not None and
                                                       (r.get("checkpoint") or "last") == "last" else None)
            if epoch is None or r.get("ci_low") is None or not r.get("trials"):
                continue  # gather's rows carry the Wilson interval of their counts
            series.setdefault(r["split"], {})[epoch] = (r["value"], (r["ci_low"], r["ci_high"]), r["trials"])
        first = part[0]
        out.append({"group": group_name(first), "env": first["env"], "seed": first.get("seed"),
                    "label": train_label(first["label"]), "run": Path(run_dir).name,
                    "ode_steps": settings[0], "samples": settings[1], "scale": first.get("scale") or "",
                    **{split: dict(sorted(v.items())) for split, v in series.items()}})
    return sorted(out, key=lambda c: (c["group"], env_key(c["env"]), c["label"], c["run"]))
