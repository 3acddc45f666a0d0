"""Atomic writes for report files: a temporary file beside the target, then ``os.replace``."""

from __future__ import annotations

import os
from pathlib import Path

from ablate.data.shards import temp_beside as _tmp
from ablate.data.shards import write_csv, write_text

__all__ = ["save_figure", "write_csv", "write_parquet", "write_text"]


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
        # no creation date in the PDF: the same results give the same bytes (no churn in git)
        metadata = {"CreationDate": None} if ext == "pdf" else None
        fig.savefig(tmp, format=ext, dpi=dpi, bbox_inches="tight", metadata=metadata)
        os.replace(tmp, path)
        paths.append(path)
    return paths
