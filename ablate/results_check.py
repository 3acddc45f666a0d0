"""Results checked before they are trusted: a ``results<tag>.json`` counts only when it reads,
its rates are in [0, 1], and its ``eval<tag>.csv`` beside it has one row per specification of
each split and gives the same rates. A sweep reruns what fails; a report leaves it out and
says why (:func:`check_results`'s message names the file and the problem)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path


class ResultsError(ValueError):
    """A results file (or its eval csv) that cannot be trusted."""


def eval_csv_of(path: Path) -> Path:
    """``results<tag>.json`` -> ``eval<tag>.csv`` beside it."""
    path = Path(path)
    return path.with_name("eval" + path.stem[len("results"):] + ".csv")


def _rate(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not 0 <= value <= 1:
        raise ResultsError(f"{where}: {value!r} is not a rate in [0, 1]")
    return float(value)


def _csv_rows(path: Path) -> list[dict]:
    try:
        with open(path, newline="") as f:
            return list(csv.DictReader(f))
    except FileNotFoundError:
        raise ResultsError(f"{path}: missing (the per-specification rows of its results file)") from None
    except (OSError, csv.Error, UnicodeDecodeError) as exc:
        raise ResultsError(f"{path}: not a readable csv ({exc})") from None


def check_results(path: Path, require_rows: bool = True) -> dict:
    """The results file at ``path``, read and checked against its eval csv (where that is
    missing: an error with ``require_rows``, else only the rates are checked); raises
    :class:`ResultsError` naming the file and the first problem."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ResultsError(f"{path}: missing") from None
    except (OSError, ValueError) as exc:
        raise ResultsError(f"{path}: not readable JSON ({str(exc).splitlines()[0]}): truncated or edited?") from None
    metrics = data.get("metrics") if isinstance(data, dict) else None
    if not isinstance(metrics, dict) or not metrics:
        raise ResultsError(f"{path}: no metrics")
    rows = _csv_rows(eval_csv_of(path)) if require_rows or eval_csv_of(path).exists() else None
    for split, m in metrics.items():
        where = f"{path}: metrics.{split}"
        if not isinstance(m, dict):
            raise ResultsError(f"{where}: not a mapping")
        rate = _rate(m.get("satisfaction"), f"{where}.satisfaction")
        for key in ("satisfaction_predicted_states", "satisfaction_paper"):
            if m.get(key) is not None:
                _rate(m[key], f"{where}.{key}")
        for template, value in (m.get("per_template") or {}).items():
            _rate(value, f"{where}.per_template.{template}")
        if rows is None:
            continue
        n = m.get("n_specs")
        part = [r for r in rows if r.get("split") == split]
        if not isinstance(n, int) or isinstance(n, bool) or n < 1 or len(part) != n:
            raise ResultsError(f"{where}.n_specs={n!r}, but {eval_csv_of(path).name} has {len(part)} rows of {split}")
        try:
            satisfied = [{"True": 1, "False": 0}[r["satisfied"]] for r in part]
        except KeyError:
            raise ResultsError(f"{eval_csv_of(path)}: a {split} row has no True/False in its satisfied column") from None
        if abs(sum(satisfied) / n - rate) > 1e-9:
            raise ResultsError(f"{where}.satisfaction={rate}, but {eval_csv_of(path).name} gives {sum(satisfied) / n}")
    return data


def refuse_nan_rows(rows: list[dict], items: list, where: Path) -> None:
    """Refuse (ValueError naming the first one) rows whose best robustness is NaN: a diverged
    model, or a start state that is not finite; such a result is never written. ``items``:
    the evaluated specifications, in the order of ``rows`` (each with ``x0``)."""
    bad = [i for i, r in enumerate(rows) if isinstance(r.get("best_rho"), float) and math.isnan(r["best_rho"])]
    if bad:
        row, x0 = rows[bad[0]], getattr(items[bad[0]], "x0", None)
        start = [float(v) for v in x0] if x0 is not None else "?"
        raise ValueError(f"{where}: {len(bad)} of {len(rows)} specifications have a NaN robustness (first: "
                         f"{row.get('split')} specification {row.get('spec')}, start state {start}): a diverged "
                         "model or a non-finite start state; nothing written")


def problem(path: Path) -> str | None:
    """Why the results file at ``path`` cannot be trusted, or None."""
    try:
        check_results(path)
    except ResultsError as exc:
        return str(exc)
    return None
