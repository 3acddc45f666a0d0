"""The on-disk dataset: HDF5 shards plus a JSON manifest, all written atomically.

A dataset folder holds ``config.json`` (the settings it was made with), ``shard-NNNNN.h5``
(one per block of specifications) and, once every shard exists, ``dataset.json`` (summary
and normalisation statistics). Readers require ``dataset.json``, so nothing half-written is
ever read. Shard layout (schema version ``SCHEMA_VERSION``)::

    attrs: schema_version, env, seed, first_spec, n_specs
    specs/  spec_index (S,) int64, formula (S,) str, template (S,) int8, split (S,) int8
            (0 train, 1 val), n_demos (S,) int16
    demos/  spec_index (N,) int64, start (N,) int16 (which start state), x0 (N, n) f32,
            states (N, T+1, n) f32, controls (N, T, m) f32, robustness (N,) f64 (exact,
            of the float64 rollout of the stored controls)
"""

from __future__ import annotations

import csv
import json
import os
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

SCHEMA_VERSION = 1
MANIFEST = "dataset.json"
CONFIG = "config.json"


class DatasetError(ValueError):
    """A dataset that is missing, incomplete, corrupt, or of another schema version."""


def shard_path(root: Path, index: int) -> Path:
    return Path(root) / f"shard-{index:05d}.h5"


def temp_beside(path: Path) -> Path:
    """Where an atomic write of ``path`` goes first (same folder, then ``os.replace``)."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def write_json(path: Path, data: dict) -> None:
    """Write JSON atomically (temporary file, then rename)."""
    tmp = temp_beside(Path(path))
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


def write_text(path: Path, text: str) -> Path:
    """Write text atomically."""
    path = Path(path)
    tmp = temp_beside(path)
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def write_csv(path: Path, columns: list[str], rows: list[dict]) -> Path:
    """Write ``rows`` under ``columns`` as CSV, atomically; ``None`` becomes an empty field."""
    path = Path(path)
    tmp = temp_beside(path)
    with open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows({k: ("" if r.get(k) is None else r[k]) for k in columns} for r in rows)
    os.replace(tmp, path)
    return path


def read_json(path: Path) -> dict:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{path}: cannot read ({exc})") from None


@dataclass
class Shard:
    """The arrays of one shard (see the module docstring for shapes)."""

    attrs: dict
    specs: dict[str, np.ndarray]
    demos: dict[str, np.ndarray]


def write_shard(path: Path, shard: Shard) -> None:
    """Write a shard atomically; identical content gives identical bytes (no timestamps)."""
    tmp = temp_beside(Path(path))
    with h5py.File(tmp, "w", track_order=True) as f:
        for key, value in shard.attrs.items():
            f.attrs[key] = value
        for group, arrays in (("specs", shard.specs), ("demos", shard.demos)):
            g = f.create_group(group, track_order=True)
            for key, value in arrays.items():
                if value.dtype.kind in "UO":
                    value = np.array([str(v) for v in value], dtype=h5py.string_dtype())
                g.create_dataset(key, data=value, track_times=False)
    os.replace(tmp, path)


def read_shard(path: Path) -> Shard:
    """Read and validate one shard; errors name the file."""
    path = Path(path)
    if not path.exists():
        raise DatasetError(f"{path}: shard is missing")
    try:
        with h5py.File(path, "r") as f:
            attrs = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in f.attrs.items()}
            version = attrs.get("schema_version")
            if version != SCHEMA_VERSION:
                raise DatasetError(
                    f"{path}: schema version {version}, this ablate reads {SCHEMA_VERSION}; "
                    "regenerate the dataset with `ablate data`"
                )
            specs = {k: v[()] for k, v in f["specs"].items()}
            demos = {k: v[()] for k, v in f["demos"].items()}
    except DatasetError:
        raise
    except (OSError, KeyError) as exc:
        raise DatasetError(f"{path}: shard is corrupt or unreadable ({exc})") from None
    specs["formula"] = np.array([s.decode() if isinstance(s, bytes) else s for s in specs["formula"]])
    return Shard(attrs, specs, demos)


def shard_is_complete(path: Path) -> bool:
    """True if the shard exists and reads back whole (used to resume)."""
    try:
        read_shard(path)
        return True
    except DatasetError:
        return False
