"""Dataset integrity: shard checksums, each shard's own fields, settings checked before any
work, and one ``ablate data`` run per folder at a time."""

from __future__ import annotations

import json
import logging
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from ablate.cli import main
from ablate.config import ConfigError
from ablate.data.generate import LOCK, DataConfig, data_config, dataset_lock, run
from ablate.data.shards import load_dataset
from ablate.data.shards import CONFIG, DIGEST, MANIFEST, DatasetError, ShardMismatch, read_shard, shard_path, write_json
from ablate.data.show import ShowConfig, show
from ablate.solver import SolverConfig

REPO = Path(__file__).resolve().parents[1]
SOLVER = SolverConfig(starts=2, inits=2, iterations=30)


def small(out: Path, **kw) -> DataConfig:
    """8 linear specs in two shards of 4."""
    return DataConfig(**{"env": "linear", "n_specs": 8, "shard_size": 4, "workers": 1, "out": str(out),
                         "solver": SOLVER, **kw})


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> Path:
    return run(small(tmp_path_factory.mktemp("integrity") / "d"), progress=False)


@pytest.fixture
def root(made, tmp_path) -> Path:
    """A private copy of the dataset, for tests that damage it."""
    dest = tmp_path / "d"
    shutil.copytree(made, dest)
    return dest


def files(root: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(root.iterdir())}


def overwrite_states(path: Path) -> None:
    """NaNs over the first demonstration's states, in place: the file stays valid HDF5."""
    with h5py.File(path, "r") as f:
        offset = f["demos/states"].id.get_offset()
    assert offset is not None
    with open(path, "r+b") as f:
        f.seek(offset)
        f.write(np.full(16, np.nan, dtype=np.float32).tobytes())


# ----------------------------------------------------------------------------- checksums


def test_the_manifest_records_a_checksum_per_shard(made) -> None:
    import hashlib

    manifest = json.loads((made / MANIFEST).read_text())
    assert manifest["checksums"] == {
        name: hashlib.sha256((made / name).read_bytes()).hexdigest() for name in manifest["shards"]}
    with h5py.File(shard_path(made, 0), "r") as f:
        assert json.loads(f.attrs["settings"]) == manifest["settings"] and DIGEST in f.attrs


def test_overwritten_states_are_refused_naming_the_shard(root, capsys) -> None:
    path = shard_path(root, 1)
    overwrite_states(path)
    with h5py.File(path, "r") as f:  # what used to train silently
        assert np.isnan(f["demos/states"][()]).any()
    with pytest.raises(DatasetError, match=r"shard-00001\.h5: shard is corrupt: its sha256 .* dataset\.json"):
        load_dataset(root)
    with pytest.raises(DatasetError, match=rf"shard-00001\.h5: shard is corrupt: its arrays do not match its {DIGEST}"):
        read_shard(path)  # without dataset.json too: the shard's own content checksum
    assert main(["data", "show", f"path={root}", "split=all"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ablate data: error:") and "shard-00001.h5" in err and len(err.strip().splitlines()) == 1


def test_a_corrupt_shard_is_regenerated_on_resume(made, root) -> None:
    overwrite_states(shard_path(root, 1))
    (root / MANIFEST).unlink()  # what the error tells the user to do (or a run killed before it)
    run(small(root), progress=False)
    assert shard_path(root, 1).read_bytes() == shard_path(made, 1).read_bytes()
    assert load_dataset(root)[0]["checksums"] == json.loads((made / MANIFEST).read_text())["checksums"]


# ----------------------------------------------------------------------------- the shards' own fields


def test_a_complete_folder_without_config_json_refuses_other_settings(root) -> None:
    (root / CONFIG).unlink()
    before = files(root)
    with pytest.raises(DatasetError, match=r"other settings \(seed\), as its dataset\.json records"):
        run(small(root, seed=1), progress=False)
    assert files(root) == before  # no seed-1 config.json
    run(small(root), progress=False)  # its own settings: config.json restored
    assert json.loads((root / CONFIG).read_text())["seed"] == 0


def test_shards_of_another_seed_are_refused_before_anything_is_written(root) -> None:
    (root / CONFIG).unlink()
    (root / MANIFEST).unlink()
    before = files(root)
    with pytest.raises(ShardMismatch, match=r"shard-00000\.h5: seed is 0, expected 1"):
        run(small(root, seed=1), progress=False)
    assert files(root) == before


def test_shards_of_other_solver_settings_are_refused(root) -> None:
    (root / CONFIG).unlink()
    (root / MANIFEST).unlink()
    with pytest.raises(ShardMismatch, match=r"shard-00000\.h5: settings differ from the dataset's \(solver\)"):
        run(small(root, solver=SolverConfig(starts=2, inits=2, iterations=31)), progress=False)


def test_shards_beyond_these_settings_are_refused(root) -> None:
    (root / CONFIG).unlink()
    (root / MANIFEST).unlink()
    with pytest.raises(DatasetError, match=r"holds shard-00001\.h5, beyond the 1 shards"):
        run(small(root, n_specs=4), progress=False)


def test_an_old_dataset_without_checksums_is_read_with_its_fields_checked(root, caplog) -> None:
    """Datasets made before checksums: read (with a warning), each shard's fields still checked."""
    manifest = json.loads((root / MANIFEST).read_text())
    del manifest["checksums"]
    write_json(root / MANIFEST, manifest)
    for i in range(2):  # as an older ablate wrote them
        with h5py.File(shard_path(root, i), "r+") as f:
            del f.attrs["settings"], f.attrs[DIGEST]
    with caplog.at_level(logging.WARNING):
        _, specs, _ = load_dataset(root)
    assert specs["spec_index"].tolist() == list(range(8))
    assert "no shard checksums" in caplog.text and "regenerate" in caplog.text
    shutil.copy(shard_path(root, 0), shard_path(root, 1))  # a shard in the wrong place
    with pytest.raises(ShardMismatch, match=r"shard-00001\.h5: first_spec is 0, expected 4"):
        load_dataset(root)
    with pytest.raises(ShardMismatch, match=r"shard-00001\.h5: first_spec"):
        show(ShowConfig(path=str(root), split="all", n=100))


# ----------------------------------------------------------------------------- settings


@pytest.mark.parametrize("key,value,rule", [
    ("n_specs", "0", ">= 1"), ("demos_per_spec", "-1", ">= 1"), ("demos_per_spec", "0", ">= 1"),
    ("shard_size", "0", ">= 1"), ("workers", "0", ">= 1"), ("seed", "-1", ">= 0"),
    ("solver.starts", "0", ">= 1"), ("solver.inits", "0", ">= 1"), ("solver.iterations", "0", ">= 1"),
    ("solver.lr", "0.0", "> 0"), ("solver.tau", "-1.0", "> 0"),
])
def test_out_of_range_settings_are_refused_before_any_work(tmp_path, capsys, key, value, rule) -> None:
    out = tmp_path / "d"
    # tiny otherwise, so that a run that does not refuse is over soon
    args = ["n_specs=4", "shard_size=4", "workers=1", "solver.starts=2", "solver.inits=2", "solver.iterations=2",
            f"{key}={value}", f"out={out}"]
    assert main(["data", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ablate data: error:") and f"{key}={value}" in err and rule in err, err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
    with pytest.raises(ConfigError, match=rf"{re.escape(key)}={value} is out of range"):
        run(data_config(args), progress=False)
    assert not out.exists()


# ----------------------------------------------------------------------------- the lock


HOLDER = """
import sys
from ablate.data.generate import dataset_lock
with dataset_lock(sys.argv[1]):
    print("locked", flush=True)
    sys.stdin.read()
"""


def test_a_second_run_on_a_folder_is_refused_and_a_killed_one_leaves_no_lock(tmp_path, capsys) -> None:
    out = tmp_path / "d"
    out.mkdir()
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], env=env, cwd=REPO, text=True,
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(DatasetError, match=rf"another `ablate data` run .* holds the lock {out / LOCK}"):
            run(small(out), progress=False)
        assert main(["data", "env=linear", "n_specs=8", "shard_size=4", f"out={out}"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("ablate data: error:") and str(out / LOCK) in err and "Traceback" not in err
        assert (out / LOCK).exists() and not (out / CONFIG).exists()  # the refused run touched nothing
    finally:
        holder.send_signal(signal.SIGKILL)  # dies holding the lock: the kernel releases it
        holder.wait()
    assert (out / LOCK).exists()  # left behind, but no longer locked
    run(small(out), progress=False)
    assert (out / MANIFEST).exists() and not (out / LOCK).exists()


def test_two_calls_in_one_process_exclude_each_other(tmp_path) -> None:
    out = tmp_path / "d"
    out.mkdir()
    with dataset_lock(out):
        with pytest.raises(DatasetError, match="another `ablate data` run"):
            run(small(out), progress=False)
    with dataset_lock(out):  # released and removed on the way out, so it can be taken again
        assert (out / LOCK).exists()
    assert not (out / LOCK).exists()


def test_a_waiting_run_waits_for_the_lock_then_finds_the_dataset(tmp_path) -> None:
    """``ablate fit`` (two sweep cells needing one dataset) waits instead of failing."""
    import threading

    out = tmp_path / "d"
    out.mkdir()
    done: list[Path] = []
    with dataset_lock(out):
        waiter = threading.Thread(target=lambda: done.append(run(small(out), progress=False, wait=True)))
        waiter.start()
        waiter.join(timeout=1.0)
        assert waiter.is_alive() and not done  # blocked on the lock, nothing written
        assert not (out / "config.json").exists()
    waiter.join(timeout=120)
    assert done == [out] and (out / "dataset.json").exists() and not (out / LOCK).exists()


def test_a_complete_dataset_with_a_truncated_shard_is_repaired_not_called_complete(root, caplog) -> None:
    shard = shard_path(root, 1)
    good = files(root)
    shard.write_bytes(shard.read_bytes()[:100])  # killed mid-copy, or a full disk
    with caplog.at_level(logging.WARNING):
        assert run(small(root), progress=False) == root
    assert "damaged shard" in caplog.text and shard.name in caplog.text
    assert shard.read_bytes() == good[shard.name]  # made again, byte for byte (the draws depend on the seed only)
    load_dataset(root)


def test_a_full_disk_is_one_line_naming_the_folder_and_leaves_no_temporary(tmp_path, monkeypatch, capsys) -> None:
    import ablate.data.shards as shards

    real = shards.h5py.File

    def full(path, *args, **kwargs):  # the file is made, then the disk fills while it is written
        handle = real(path, *args, **kwargs)
        handle.close()
        raise OSError(f"Unable to synchronously create dataset (file write failed: errno = 28, error message "
                      f"= 'No space left on device', file name = '{path}')")

    monkeypatch.setattr(shards.h5py, "File", full)
    out = tmp_path / "d"
    assert main(["data", "env=linear", "n_specs=4", "shard_size=2", "workers=1", f"out={out}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the disk is full" in err and str(out) in err and "Traceback" not in err
    assert not [p.name for p in out.iterdir() if ".tmp-" in p.name]
