"""Atomic writes for report files: a temporary file beside the target, then ``os.replace``."""

from __future__ import annotations

import csv
import os
from pathlib import Path


def _tmp(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def write_text(path: Path, text: str) -> Path:
    path = Path(path)
    tmp = _tmp(path)
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def write_csv(path: Path, columns: list[str], rows: list[dict]) -> Path:
    """``rows`` under ``columns``; ``None`` is written as an empty field."""
    path = Path(path)
    tmp = _tmp(path)
    with open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows({k: ("" if r.get(k) is None else r[k]) for k in columns} for r in rows)
    os.replace(tmp, path)
    return path


def write_parquet(path: Path, columns: list[str], rows: list[dict]) -> Path | None:
    """The same table as parquet when pyarrow is installed; ``None`` (nothing written) if not."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    path = Path(path)
    tmp = _tmp(path)
    pq.write_table(pa.Table.from_pylist([{k: r.get(k) for k in columns} for r in rows]), tmp)
    os.replace(tmp, path)
    return path


def save_figure(fig, folder: Path, name: str, dpi: int = 110) -> list[Path]:
    """``<folder>/<name>.pdf`` and ``.png`` of a matplotlib ``Figure``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("pdf", "png"):
        path = folder / f"{name}.{ext}"
        tmp = _tmp(path)
        fig.savefig(tmp, format=ext, dpi=dpi, bbox_inches="tight")
        os.replace(tmp, path)
        paths.append(path)
    return paths
