"""The on-disk dataset: HDF5 shards plus a JSON manifest, all written atomically.

A dataset folder holds ``config.json`` (the settings it was made with), ``shard-NNNNN.h5``
(one per block of specifications) and, once every shard exists, ``dataset.json`` (summary
and normalisation statistics). Readers require ``dataset.json``, so nothing half-written is
ever read. Shard layout (schema version ``SCHEMA_VERSION``)::

    attrs: schema_version, env, seed, first_spec, n_specs, settings (JSON: the dataset's
           content settings), content_sha256 (of the attrs and arrays, see ``content_digest``)
    specs/  spec_index (S,) int64, formula (S,) str, template (S,) int8, split (S,) int8
            (0 train, 1 val), n_demos (S,) int16
    demos/  spec_index (N,) int64, start (N,) int16 (which start state), x0 (N, n) f32,
            states (N, T+1, n) f32, controls (N, T, m) f32, robustness (N,) f64 (exact,
            of the float64 rollout of the stored controls)

Integrity: ``dataset.json`` records the SHA-256 of every shard file (``checksums``), checked
on every read, and each shard's own fields (env, seed, first_spec, n_specs, settings) are
checked against the dataset's settings; a shard also checks its own ``content_sha256``, so a
corrupt shard is found on resume too, before any ``dataset.json`` exists. Datasets made before
these were recorded (no ``checksums``, shards without ``settings`` / ``content_sha256``) are
read with the checks their files allow and a warning to regenerate them.
"""

from __future__ import annotations

import csv
import errno
import hashlib
import io
import json
import logging
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

SCHEMA_VERSION = 1
MANIFEST = "dataset.json"
CONFIG = "config.json"
DIGEST = "content_sha256"
log = logging.getLogger(__name__)


class DatasetError(ValueError):
    """A dataset that is missing, incomplete, corrupt, or of another schema version."""


class ShardMismatch(DatasetError):
    """A readable shard that belongs to another dataset (its own fields say so)."""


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
    sha256: str = ""  # of the file it was read from


def content_digest(attrs: dict, specs: dict, demos: dict) -> str:
    """SHA-256 of a shard's attrs (but its digest) and arrays, name by name: the same for the
    arrays written and the arrays read back."""
    h = hashlib.sha256(json.dumps({k: v for k, v in attrs.items() if k != DIGEST}, sort_keys=True).encode())
    for group, arrays in (("specs", specs), ("demos", demos)):
        for key in sorted(arrays):
            value = np.asarray(arrays[key])
            if value.dtype.kind in "UOS":
                items = [v.encode() if isinstance(v, str) else bytes(v) for v in value.tolist()]
                h.update(f"{group}/{key}:str{len(items)}".encode())
                for item in items:
                    h.update(len(item).to_bytes(8, "little") + item)
            else:
                value = np.ascontiguousarray(value)
                h.update(f"{group}/{key}:{value.dtype.str}{value.shape}".encode() + value.tobytes())
    return h.hexdigest()


def write_shard(path: Path, shard: Shard) -> None:
    """Write a shard atomically; identical content gives identical bytes (no timestamps)."""
    path = Path(path)
    tmp = temp_beside(path)
    attrs = {k: v for k, v in shard.attrs.items() if k != DIGEST}
    attrs[DIGEST] = content_digest(attrs, shard.specs, shard.demos)
    try:
        with h5py.File(tmp, "w", track_order=True) as f:
            for key, value in attrs.items():
                f.attrs[key] = value
            for group, arrays in (("specs", shard.specs), ("demos", shard.demos)):
                g = f.create_group(group, track_order=True)
                for key, value in arrays.items():
                    if value.dtype.kind in "UO":
                        value = np.array([str(v) for v in value], dtype=h5py.string_dtype())
                    g.create_dataset(key, data=value, track_times=False)
        os.replace(tmp, path)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)  # never a stale temporary beside the shards
        if isinstance(exc, OSError) and disk_full(exc):
            raise DatasetError(f"{path.parent}: the disk is full (no space left on device) while writing "
                               f"{path.name}; free space there (df -h {path.parent}) and rerun: the finished "
                               "shards are kept") from None
        raise


def disk_full(exc: OSError) -> bool:
    """True for a write that failed for want of space (h5py's errors carry the errno in text)."""
    return exc.errno in (errno.ENOSPC, errno.EDQUOT) or "No space left on device" in str(exc)


def expected_fields(settings: dict, index: int) -> dict:
    """The fields shard ``index`` of a dataset with these content settings must carry."""
    first = index * settings["shard_size"]
    return {"env": settings["env"], "seed": settings["seed"], "first_spec": first,
            "n_specs": min(settings["shard_size"], settings["n_specs"] - first), "settings": settings}


def _check_fields(path: Path, attrs: dict, expect: dict) -> None:
    """Refuse a shard whose own fields differ from ``expect`` (old shards lack ``settings``)."""
    for key, want in expect.items():
        have = attrs.get(key)
        if key == "settings" and have is not None:
            try:
                have = json.loads(have)
            except (TypeError, json.JSONDecodeError):
                raise DatasetError(f"{path}: shard is corrupt: its settings are not JSON") from None
            diff = sorted(k for k in set(have) | set(want) if have.get(k) != want.get(k))
            if diff:
                raise ShardMismatch(f"{path}: settings differ from the dataset's ({', '.join(diff)}): "
                                    "the shard belongs to another dataset; delete it or choose another out=")
        elif key != "settings" and have != want:
            raise ShardMismatch(f"{path}: {key} is {have!r}, expected {want!r}: the shard belongs to "
                                "another dataset; delete it or choose another out=")


def read_shard(path: Path, sha256: str | None = None, expect: dict | None = None) -> Shard:
    """Read and validate one shard; errors name the file. ``sha256``: the file's checksum as
    recorded in ``dataset.json``; ``expect``: its fields (:func:`expected_fields`)."""
    path = Path(path)
    if not path.exists():
        raise DatasetError(f"{path}: shard is missing")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DatasetError(f"{path}: shard is corrupt or unreadable ({exc})") from None
    digest = hashlib.sha256(data).hexdigest()
    try:
        with h5py.File(io.BytesIO(data), "r") as f:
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
    except (OSError, KeyError, ValueError) as exc:
        raise DatasetError(f"{path}: shard is corrupt or unreadable ({exc})") from None
    if sha256 is not None and digest != sha256:
        raise DatasetError(
            f"{path}: shard is corrupt: its sha256 is {digest[:16]}..., {MANIFEST} records "
            f"{sha256[:16]}...; delete it and {MANIFEST}, then rerun `ablate data` with the same settings"
        )
    specs["formula"] = np.array([s.decode() if isinstance(s, bytes) else s for s in specs["formula"]])
    if DIGEST in attrs and content_digest(attrs, specs, demos) != attrs[DIGEST]:
        raise DatasetError(f"{path}: shard is corrupt: its arrays do not match its {DIGEST}; "
                           "delete it, then rerun `ablate data` with the same settings")
    if expect is not None:
        _check_fields(path, attrs, expect)
    return Shard(attrs, specs, demos, digest)


def shard_is_complete(path: Path, expect: dict | None = None) -> bool:
    """True if the shard exists and reads back whole (used to resume); a shard of another
    dataset (:class:`ShardMismatch`) is an error, not a shard to overwrite."""
    try:
        read_shard(path, expect=expect)
        return True
    except ShardMismatch:
        raise
    except DatasetError:
        return False


def dataset_shards(root: Path, manifest: dict) -> Iterator[Shard]:
    """The shards of a complete dataset in order, each checked against ``dataset.json``."""
    root = Path(root)
    try:
        names, sums = manifest["shards"], manifest.get("checksums")
        expect = [expected_fields(manifest["settings"], i) for i in range(len(names))]
    except (KeyError, TypeError, AttributeError):
        raise DatasetError(f"{root / MANIFEST}: not a dataset manifest (no settings or shards); "
                           "regenerate the dataset with `ablate data`") from None
    if sums is None:
        log.warning("%s: %s records no shard checksums (an older ablate made it); shards are checked by "
                    "their own fields only: regenerate the dataset to add them", root, MANIFEST)
    for index, name in enumerate(names):
        if sums is not None and name not in sums:
            raise DatasetError(f"{root / MANIFEST}: no checksum for {name}; regenerate the dataset")
        yield read_shard(root / name, sums[name] if sums is not None else None, expect[index])


def load_dataset(root: Path) -> tuple[dict, dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Manifest, specs and demos of a complete dataset, shards concatenated (each checked
    against its checksum in ``dataset.json`` and the dataset's settings)."""
    root = Path(root)
    if not (root / MANIFEST).exists():
        raise DatasetError(
            f"{root}: no {MANIFEST}, so the dataset is missing or unfinished; "
            "run `ablate data ...` with the same settings to finish it"
        )
    manifest = read_json(root / MANIFEST)
    shards = list(dataset_shards(root, manifest))
    if not shards:
        raise DatasetError(f"{root / MANIFEST}: lists no shards; regenerate the dataset with `ablate data`")
    specs = {k: np.concatenate([s.specs[k] for s in shards]) for k in shards[0].specs}
    demos = {k: np.concatenate([s.demos[k] for s in shards]) for k in shards[0].demos}
    return manifest, specs, demos
