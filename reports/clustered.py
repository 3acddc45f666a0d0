"""Intervals of rates pooled over repeats (seeds, repeated evaluations), clustered by
specification: a seed evaluates the same specifications again, so the specifications, each
with all its repeats, are what is resampled (:func:`reports.stats.cluster_bootstrap`), not the
(repeat, specification) evaluations as if they were independent trials.

The outcomes per specification come from each results file's eval csv
(:func:`reports.gather.eval_csv`): ``satisfied`` (``satisfied_predicted`` for
``satisfaction_predicted_states``) of the rows of the tidy row's split, a template's metric
only its template's rows.
"""

from __future__ import annotations

import csv
from functools import lru_cache
from pathlib import Path

import numpy as np

from reports.gather import eval_csv
from reports.stats import pooled_rate_interval

TRUE = {"true", "1", "1.0", "yes"}
COLUMN = {"satisfaction": "satisfied", "satisfaction_predicted_states": "satisfied_predicted",
          "satisfaction_paper": "satisfied_paper"}


@lru_cache(maxsize=512)
def _read(path: str, mtime: float) -> tuple[dict, ...]:
    with open(path, newline="") as f:
        return tuple(csv.DictReader(f))


def spec_outcomes(row: dict) -> dict[int, bool] | None:
    """spec index -> outcome of one tidy rate row, from its eval csv (None where there is none,
    it cannot be read, or it lacks the outcome's column)."""
    path = eval_csv(Path(row["run_dir"]) / row["results_file"])
    metric = row["metric"]
    column = COLUMN.get(metric, "satisfied")
    template = metric[len("template_"):] if metric.startswith("template_") else None
    try:
        rows = _read(str(path), path.stat().st_mtime)
        return {int(r["spec"]): str(r[column]).strip().lower() in TRUE for r in rows
                if r.get("split") == row["split"] and (template is None or r.get("template") == template)}
    except (OSError, KeyError, ValueError, TypeError, csv.Error):
        return None


def pooled_interval(part: list[dict]) -> tuple[tuple[float, float] | None, int | None, int]:
    """(95% interval, specifications, repeats) of a rate pooled over the tidy rows ``part`` (one
    per repeat): :func:`reports.stats.pooled_rate_interval`, the cluster bootstrap over
    specifications; None where a repeat's eval csv is missing (its specifications are unknown)."""
    found = [spec_outcomes(r) for r in part]
    if any(f is None for f in found) or not any(found):
        return None, None, len(part)
    specs = sorted(set().union(*found))
    index = {s: i for i, s in enumerate(specs)}
    m = np.full((len(specs), len(found)), np.nan)
    for j, outcomes in enumerate(found):
        for s, ok in outcomes.items():
            m[index[s], j] = float(ok)
    return pooled_rate_interval(m), len(specs), len(part)


def seconds_quartiles(part: list[dict]) -> tuple[float, float] | None:
    """The first and third quartile of the seconds per specification over the eval csvs of
    the tidy rows ``part`` (their split's rows; None where a csv or its ``seconds`` is missing)."""
    values = []
    for row in part:
        path = eval_csv(Path(row["run_dir"]) / row["results_file"])
        try:
            values += [float(r["seconds"]) for r in _read(str(path), path.stat().st_mtime)
                       if r.get("split") == row["split"] and r.get("seconds") not in (None, "")]
        except (OSError, KeyError, ValueError, TypeError, csv.Error):
            return None
    if not values:
        return None
    q1, q3 = np.quantile(values, [0.25, 0.75])
    return float(q1), float(q3)
