"""The dataset pipeline: generation, HDF5 shards, resume, errors, the DataModule, show."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

import envs
from ablate.cli import main
from ablate.config import ConfigError, apply_overrides
from ablate.data import generate
from ablate.data.generate import (
    VAL_EVERY,
    DataConfig,
    dataset_dir,
    generate_shard,
    run,
    single_thread,
)
from ablate.data.module import (
    Normalizer,
    STLDataModule,
    collate_sequences,
    load_dataset,
)
from ablate.data.shards import (
    CONFIG,
    MANIFEST,
    SCHEMA_VERSION,
    DatasetError,
    read_shard,
    shard_path,
    write_json,
)
from ablate.data.show import ShowConfig, show
from ablate.solver import SolverConfig
from ablate.stl import parse, robustness
from ablate.stl.encode import TOKEN_DIM, sequence
from ablate.stl.templates import TEMPLATES

REPO = Path(__file__).resolve().parents[1]
SOLVER = SolverConfig(starts=2, inits=2, iterations=30)
TIMING_KEYS = ("seconds_last_run", "shards_generated_last_run")


def small(out: Path, **kw) -> DataConfig:
    """A tiny configuration: 10 linear specs in shards of 4 (the last one holds 2)."""
    settings = {"env": "linear", "n_specs": 10, "shard_size": 4, "workers": 1, "out": str(out),
                "solver": SOLVER}
    return DataConfig(**{**settings, **kw})


@pytest.fixture(scope="module")
def linear_root(tmp_path_factory) -> Path:
    """One small linear dataset for the tests that only read it."""
    return run(small(tmp_path_factory.mktemp("data") / "linear"), progress=False)


@pytest.fixture(scope="module")
def dubins_root(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "dubins"
    return run(DataConfig(env="dubins", n_specs=4, shard_size=4, workers=1, out=str(out),
                          solver=SOLVER), progress=False)


def copy_of(root: Path, tmp_path: Path) -> Path:
    dest = tmp_path / "copy"
    shutil.copytree(root, dest)
    return dest


def snapshot(root: Path) -> dict[str, tuple[int, bytes]]:
    return {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in sorted(root.iterdir())}


def shard_files(root: Path) -> list[Path]:
    return sorted(root.glob("shard-*.h5"))


# ----------------------------------------------------------------------------- content


def verify_demos(root: Path) -> int:
    """Re-check every stored demonstration against the env and the formula; returns the count."""
    manifest, specs, demos = load_dataset(root)
    settings = manifest["settings"]
    env = envs.make(settings["env"])
    T, n, m = env.horizon, env.state_dim, env.control_dim
    N = len(demos["spec_index"])
    assert demos["x0"].shape == (N, n) and demos["x0"].dtype == np.float32
    assert demos["states"].shape == (N, T + 1, n) and demos["states"].dtype == np.float32
    assert demos["controls"].shape == (N, T, m) and demos["controls"].dtype == np.float32
    assert demos["robustness"].dtype == np.float64

    limit = np.asarray(env.control_limit, dtype=np.float64)
    assert np.all(np.abs(demos["controls"].astype(np.float64)) <= limit)

    formula_of = dict(zip(specs["spec_index"].tolist(), specs["formula"]))
    x0 = torch.from_numpy(demos["x0"].astype(np.float64))
    u = torch.from_numpy(demos["controls"].astype(np.float64))
    states = env.rollout(x0, u)
    assert states.dtype == torch.float64
    # stored states are the float64 rollout rounded to float32
    np.testing.assert_allclose(states.numpy(), demos["states"].astype(np.float64),
                               rtol=2.0**-23, atol=1e-6)
    np.testing.assert_array_equal(demos["states"][:, 0], demos["x0"])
    pos = env.positions(states)
    rho = np.array([
        robustness(parse(formula_of[int(s)]), pos[j:j + 1]).item()
        for j, s in enumerate(demos["spec_index"])
    ])
    np.testing.assert_allclose(rho, demos["robustness"], rtol=1e-12, atol=1e-12)
    assert np.all(rho > 0)

    # per spec: n_demos rows, at most demos_per_spec, best first, distinct start states
    for index, count in zip(specs["spec_index"].tolist(), specs["n_demos"].tolist()):
        rows = np.flatnonzero(demos["spec_index"] == index)
        assert len(rows) == count <= settings["demos_per_spec"]
        r = demos["robustness"][rows]
        assert np.all(np.diff(r) <= 0), f"spec {index}: robustness not decreasing {r}"
        assert len(set(demos["start"][rows].tolist())) == len(rows)
    return N


def test_linear_demos_verify_exactly(linear_root) -> None:
    assert verify_demos(linear_root) > 0


def test_dubins_demos_verify_exactly(dubins_root) -> None:
    _, specs, demos = load_dataset(dubins_root)
    assert demos["states"].shape[-1] == 4 and len(specs["spec_index"]) == 4
    assert verify_demos(dubins_root) > 0


def test_specs_follow_the_documented_scheme(linear_root) -> None:
    """Spec i: template i % 4, rng default_rng([seed, i]); start 0 is the task's own x0."""
    manifest, specs, demos = load_dataset(linear_root)
    env = envs.make("linear")
    assert specs["spec_index"].tolist() == list(range(10))
    assert len(manifest["shards"]) == 3
    for i, text, template in zip(specs["spec_index"], specs["formula"], specs["template"]):
        task = env.sample_task(TEMPLATES[i % len(TEMPLATES)], np.random.default_rng([0, int(i)]))
        assert text == str(task.formula)
        assert template == i % len(TEMPLATES)
        own = (demos["spec_index"] == i) & (demos["start"] == 0)
        for row in np.flatnonzero(own):
            np.testing.assert_array_equal(demos["x0"][row], task.x0.astype(np.float32))
    # the manifest's per-template table adds up to the shards
    table = manifest["templates"]
    assert sum(r["specs"] for r in table.values()) == 10
    assert sum(r["demos"] for r in table.values()) == len(demos["spec_index"])
    assert manifest["schema_version"] == SCHEMA_VERSION
    for i in range(3):
        assert read_shard(shard_path(linear_root, i)).attrs["schema_version"] == SCHEMA_VERSION


# ----------------------------------------------------------------------------- determinism


def test_same_settings_give_identical_bytes(linear_root, tmp_path) -> None:
    again = run(small(tmp_path / "again"), progress=False)
    a, b = shard_files(linear_root), shard_files(again)
    assert [p.name for p in a] == [p.name for p in b] == [f"shard-{i:05d}.h5" for i in range(3)]
    for x, y in zip(a, b):
        assert x.read_bytes() == y.read_bytes(), x.name
    ma, mb = json.loads((linear_root / MANIFEST).read_text()), json.loads((again / MANIFEST).read_text())
    for key in TIMING_KEYS:
        assert key in ma and key in mb
        ma.pop(key), mb.pop(key)
    assert ma == mb
    assert (linear_root / CONFIG).read_bytes() == (again / CONFIG).read_bytes()


@pytest.mark.heavy(16)
def test_worker_count_does_not_change_the_bytes(linear_root, tmp_path) -> None:
    pooled = run(small(tmp_path / "pooled", workers=2), progress=False)
    for x, y in zip(shard_files(linear_root), shard_files(pooled), strict=True):
        assert x.read_bytes() == y.read_bytes(), x.name


def test_another_seed_gives_other_formulas(linear_root) -> None:
    _, specs, _ = load_dataset(linear_root)
    with single_thread():  # as run() does; many threads on a busy machine are slower
        other = generate_shard(small("", seed=1), 0)
    assert other.attrs["seed"] == 1
    assert other.specs["spec_index"].tolist() == [0, 1, 2, 3]
    mine = specs["formula"][:4].tolist()
    theirs = [str(f) for f in other.specs["formula"]]
    assert all(a != b for a, b in zip(mine, theirs))


# ----------------------------------------------------------------------------- resume


def data_command(out: Path) -> list[str]:
    # 24 specs in shards of 4: several shards are still to solve when the first appears, so
    # the run cannot finish in the few milliseconds between seeing it and killing the run.
    # One worker: a pool's start-up (each process imports torch) would dominate the test.
    return [sys.executable, "-m", "ablate", "data", "env=linear", "n_specs=24", "shard_size=4",
            "solver.starts=2", "solver.inits=2", "solver.iterations=30", "workers=1",
            f"out={out}"]


TMP_NAME = re.compile(r"^\.(shard-\d{5}\.h5|dataset\.json|config\.json)\.tmp-\d+$")


@pytest.mark.heavy(23)
def test_interrupted_run_resumes_to_the_same_bytes(tmp_path) -> None:
    killed = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    log = (tmp_path / "killed.log").open("w")
    # its own process group, so that the kill takes any worker processes with it
    proc = subprocess.Popen(data_command(killed), env=env, cwd=REPO, stdout=log, stderr=log,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not shard_files(killed):
            assert proc.poll() is None, (tmp_path / "killed.log").read_text()
            assert time.monotonic() < deadline, "no shard after 120 s"
            time.sleep(0.002)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        log.close()
    assert proc.returncode == -signal.SIGKILL
    # if the run had got to the end, this test would prove nothing about resuming
    assert not (killed / MANIFEST).exists(), "the run finished before it was killed"
    done = shard_files(killed)
    assert 1 <= len(done) < 6
    kept = {p.name: p.stat().st_mtime_ns for p in done}
    # what a kill in the middle of a write leaves (the kill above may or may not have)
    stale = killed / ".shard-00005.h5.tmp-999999"
    stale.write_bytes(b"half a shard")

    finished = subprocess.run(data_command(killed), env=env, cwd=REPO, capture_output=True,
                              text=True, timeout=300, check=False)
    assert finished.returncode == 0, finished.stderr
    assert f"dataset: {killed}" in finished.stdout

    # the uninterrupted reference, in this process
    fresh = run(apply_overrides(DataConfig(), data_command(tmp_path / "fresh")[4:]), progress=False)
    names = [f"shard-{i:05d}.h5" for i in range(6)]
    assert [p.name for p in shard_files(killed)] == [p.name for p in shard_files(fresh)] == names
    for name in names:
        assert (killed / name).read_bytes() == (fresh / name).read_bytes(), name

    manifest = json.loads((killed / MANIFEST).read_text())
    assert manifest["shards"] == names  # a leftover temporary file is never listed
    assert manifest["shards_generated_last_run"] == 6 - len(done)
    assert {n: (killed / n).stat().st_mtime_ns for n in kept} == kept  # kept, not regenerated
    # only the killed run may have left temporary files, all hidden
    assert stale.exists()
    for p in killed.iterdir():
        if p.name.startswith("."):
            assert p == stale or p.name.endswith(f".tmp-{proc.pid}"), p.name
            assert TMP_NAME.match(p.name), p.name
        else:
            assert p.name in {*names, MANIFEST, CONFIG}, p.name
    assert not [p for p in fresh.iterdir() if p.name.startswith(".")]
    _, specs, demos = load_dataset(killed)
    assert specs["spec_index"].tolist() == list(range(24))
    fresh_manifest, _, fresh_demos = load_dataset(fresh)
    assert fresh_manifest["stats"] == manifest["stats"]
    np.testing.assert_array_equal(demos["states"], fresh_demos["states"])


def test_a_complete_folder_is_left_alone(tmp_path, monkeypatch) -> None:
    root = run(small(tmp_path / "d", n_specs=4), progress=False)
    before = snapshot(root)

    def fail(*args, **kwargs):
        raise AssertionError("a complete dataset must not be regenerated")

    monkeypatch.setattr(generate, "generate_shard", fail)
    monkeypatch.setattr(generate, "build_manifest", fail)
    start = time.perf_counter()
    assert run(small(tmp_path / "d", n_specs=4, workers=3), progress=False) == root
    assert time.perf_counter() - start < 2.0
    assert snapshot(root) == before


def test_default_folder_is_under_ablate_home(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("ABLATE_HOME", str(tmp_path / "home"))
    config = DataConfig(env="linear", n_specs=2, shard_size=2, workers=1, solver=SOLVER)
    expected = tmp_path / "home" / "data" / "linear-n2-d2-s0"
    assert dataset_dir(config) == expected
    assert dataset_dir(small(tmp_path / "x")) == tmp_path / "x"
    assert dataset_dir(DataConfig(env="dubins", n_specs=7, demos_per_spec=3, seed=5)) == (
        tmp_path / "home" / "data" / "dubins-n7-d3-s5")
    root = run(config, progress=False)
    assert root == expected and (expected / MANIFEST).exists() and (expected / CONFIG).exists()


# ----------------------------------------------------------------------------- errors


def test_unknown_env_lists_the_choices(tmp_path) -> None:
    with pytest.raises(ValueError, match="unknown env 'walker'") as info:
        run(small(tmp_path / "w", env="walker"), progress=False)
    assert "dubins" in str(info.value) and "linear" in str(info.value)
    assert not (tmp_path / "w").exists()


def test_cli_rejects_unknown_keys_and_envs(tmp_path, capsys) -> None:
    assert main(["data", "nspecs=3"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ablate data: error:") and "nspecs" in err and "n_specs" in err
    assert "Traceback" not in err
    with pytest.raises(ConfigError, match="n_specs"):
        apply_overrides(DataConfig(), ["nspecs=3"])
    assert main(["data", "env=walker", f"out={tmp_path / 'w'}"]) == 2
    err = capsys.readouterr().err
    assert "ablate data: error:" in err and "choose one of" in err and "dubins" in err and "linear" in err


def test_other_settings_in_an_existing_folder_are_refused(linear_root, tmp_path, capsys) -> None:
    root = copy_of(linear_root, tmp_path)
    before = snapshot(root)
    with pytest.raises(DatasetError, match=r"other settings \(seed\)"):
        run(small(root, seed=1), progress=False)
    with pytest.raises(DatasetError, match="demos_per_spec"):
        run(small(root, demos_per_spec=3), progress=False)
    with pytest.raises(DatasetError, match=r"solver"):
        run(small(root, solver=SolverConfig(starts=2, inits=2, iterations=31)), progress=False)
    # workers and out are not content settings
    run(small(root, workers=2), progress=False)
    assert snapshot(root) == before
    overrides = ["env=linear", "n_specs=10", "shard_size=4", "solver.starts=2", "solver.inits=2",
                 "solver.iterations=30", f"out={root}"]
    assert main(["data", *overrides, "seed=7"]) == 2
    err = capsys.readouterr().err
    assert "ablate data: error:" in err and "(seed)" in err and "Traceback" not in err
    assert main(["data", *overrides]) == 0
    assert snapshot(root) == before


def test_missing_shard_is_named(linear_root, tmp_path) -> None:
    root = copy_of(linear_root, tmp_path)
    shard_path(root, 1).unlink()
    with pytest.raises(DatasetError, match=r"shard-00001\.h5: shard is missing"):
        load_dataset(root)


@pytest.mark.parametrize("damage", ["garbage", "truncated", "empty"])
def test_corrupt_shard_is_named(linear_root, tmp_path, damage, capsys) -> None:
    root = copy_of(linear_root, tmp_path)
    path = shard_path(root, 2)
    data = path.read_bytes()
    path.write_bytes({"garbage": b"not an hdf5 file " * 64, "truncated": data[: len(data) // 2],
                      "empty": b""}[damage])
    with pytest.raises(DatasetError, match=r"shard-00002\.h5: shard is corrupt"):
        load_dataset(root)
    assert main(["data", "show", f"path={root}", "split=all"]) == 2
    err = capsys.readouterr().err
    assert "ablate data: error:" in err and "shard-00002.h5" in err and "Traceback" not in err


def test_other_schema_version_is_refused(linear_root, tmp_path) -> None:
    root = copy_of(linear_root, tmp_path)
    with h5py.File(shard_path(root, 0), "r+") as f:
        f.attrs["schema_version"] = 999
    with pytest.raises(DatasetError, match=r"shard-00000\.h5: schema version 999") as info:
        load_dataset(root)
    assert f"reads {SCHEMA_VERSION}" in str(info.value)


def test_unfinished_folder_is_refused(linear_root, tmp_path, capsys, monkeypatch) -> None:
    root = copy_of(linear_root, tmp_path)
    (root / MANIFEST).unlink()
    with pytest.raises(DatasetError, match="dataset.json"):
        load_dataset(root)
    with pytest.raises(DatasetError, match="dataset.json"):
        STLDataModule(root).setup()
    with pytest.raises(DatasetError, match="dataset.json"):
        show(ShowConfig(path=str(root)))
    assert main(["data", "show", f"path={root}"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ablate data: error:") and "dataset.json" in err
    assert "Traceback" not in err
    assert main(["data", "show", f"path={tmp_path / 'nowhere'}"]) == 2
    assert "dataset.json" in capsys.readouterr().err
    # without path=, show reads the default dataset, which does not exist under this ABLATE_HOME
    monkeypatch.setenv("ABLATE_HOME", str(tmp_path / "home"))
    assert main(["data", "show"]) == 2
    err = capsys.readouterr().err
    assert str(tmp_path / "home" / "data" / "linear-n2000-d2-s0") in err and "dataset.json" in err


def test_unreadable_manifest_is_a_dataset_error(linear_root, tmp_path) -> None:
    root = copy_of(linear_root, tmp_path)
    (root / MANIFEST).write_text("{ not json")
    with pytest.raises(DatasetError, match="dataset.json"):
        load_dataset(root)


def test_write_json_is_atomic_and_sorted(tmp_path) -> None:
    path = tmp_path / "x.json"
    write_json(path, {"b": 1, "a": [1, 2]})
    assert json.loads(path.read_text()) == {"a": [1, 2], "b": 1}
    assert path.read_text().index('"a"') < path.read_text().index('"b"')
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


# ----------------------------------------------------------------------------- DataModule


@pytest.fixture(scope="module")
def module(linear_root) -> STLDataModule:
    dm = STLDataModule(linear_root, batch_size=4)
    dm.setup()
    return dm


def test_split_is_by_specification(linear_root, module) -> None:
    _, specs, demos = load_dataset(linear_root)
    idx = specs["spec_index"]
    np.testing.assert_array_equal(specs["split"], (idx % VAL_EVERY == VAL_EVERY - 1).astype(np.int8))
    train_specs = set(module.datasets["train"].spec.tolist())
    val_specs = set(module.datasets["val"].spec.tolist())
    assert val_specs and train_specs and not (train_specs & val_specs)
    assert all(i % 5 == 4 for i in val_specs) and all(i % 5 != 4 for i in train_specs)
    solved = {int(i) for i, k in zip(idx, specs["n_demos"]) if k > 0}
    assert train_specs | val_specs == solved

    # train + val hold every demonstration exactly once
    assert Counter(module.datasets["train"].spec.tolist()) + Counter(
        module.datasets["val"].spec.tolist()) == Counter(demos["spec_index"].tolist())
    norm = module.normalizer
    decoded = {name: norm.decode("states", ds.states).numpy() for name, ds in module.datasets.items()}
    for index in solved:
        name = "val" if index % 5 == 4 else "train"
        mine = decoded[name][module.datasets[name].spec == index]
        stored = demos["states"][demos["spec_index"] == index]
        gap = np.abs(mine[:, None] - stored[None]).max(axis=(2, 3))  # (k, k)
        assert sorted(gap.argmin(1).tolist()) == list(range(len(stored)))
        assert gap.min(1).max() < 1e-4


def test_normalised_training_states_are_standard(module) -> None:
    train = module.datasets["train"]
    x = train.states.double().flatten(0, 1)  # every state of every train demo
    torch.testing.assert_close(x.mean(0), torch.zeros(x.shape[1], dtype=torch.float64), atol=1e-4, rtol=0)
    torch.testing.assert_close(x.std(0, correction=0), torch.ones(x.shape[1], dtype=torch.float64),
                               atol=1e-4, rtol=0)
    u = train.controls.double().flatten(0, 1)
    torch.testing.assert_close(u.mean(0), torch.zeros(u.shape[1], dtype=torch.float64), atol=1e-4, rtol=0)
    torch.testing.assert_close(u.std(0, correction=0), torch.ones(u.shape[1], dtype=torch.float64),
                               atol=1e-4, rtol=0)


def test_normalizer_round_trips(module) -> None:
    norm = module.normalizer
    assert isinstance(norm, Normalizer)
    x = torch.randn(3, 65, 2) * 4 + 1
    torch.testing.assert_close(norm.decode("states", norm.encode("states", x)), x, atol=1e-5, rtol=1e-6)
    u = torch.rand(3, 64, 2) * 2 - 1
    torch.testing.assert_close(norm.decode("controls", norm.encode("controls", u)), u,
                               atol=1e-6, rtol=1e-6)
    stats = {"states": {"mean": [1.0, -2.0], "std": [2.0, 0.5]}}
    n = Normalizer(stats)
    torch.testing.assert_close(n.encode("states", torch.tensor([[3.0, -1.0]])), torch.tensor([[1.0, 2.0]]))


def test_train_batch_has_the_documented_shapes(linear_root, module) -> None:
    _, specs, _ = load_dataset(linear_root)
    formula_of = dict(zip(specs["spec_index"].tolist(), specs["formula"]))
    env = envs.make("linear")
    T, n, m = env.horizon, env.state_dim, env.control_dim
    batch = next(iter(module.train_dataloader()))
    B = len(batch["spec"])
    assert B == min(4, len(module.datasets["train"]))
    assert batch["states"].shape == (B, T + 1, n) and batch["states"].dtype == torch.float32
    assert batch["controls"].shape == (B, T, m)
    assert batch["x0"].shape == (B, n)
    torch.testing.assert_close(batch["x0"], batch["states"][:, 0], rtol=0, atol=0)
    cond, index = batch["cond"], batch["cond_index"]  # each distinct formula once; item i's is cond[index[i]]
    U = len(set(batch["spec"].tolist()))
    assert cond.num_graphs == U and index.shape == (B,) and sorted(set(index.tolist())) == list(range(U))
    counts = torch.bincount(cond.batch, minlength=U).tolist()
    assert [counts[j] for j in index.tolist()] == [parse(formula_of[s]).num_nodes for s in batch["spec"].tolist()]
    assert cond.x.shape == (sum(counts), 8)
    assert cond.edge_index.shape == (2, sum(counts) - U)  # one tree per graph
    val = next(iter(module.val_dataloader()))
    assert all(s % 5 == 4 for s in val["spec"].tolist())


def test_sequence_features_collate_with_padding(linear_root) -> None:
    _, specs, _ = load_dataset(linear_root)
    formula_of = dict(zip(specs["spec_index"].tolist(), specs["formula"]))
    dm = STLDataModule(linear_root, batch_size=5, featurize=sequence, collate=collate_sequences)
    for batch in dm.train_dataloader():
        padded, lengths = batch["cond"]
        index = batch["cond_index"].tolist()  # item i's formula is row index[i]
        tokens = [sequence(parse(formula_of[s])) for s in batch["spec"].tolist()]
        assert [lengths[j] for j in index] == [t.shape[0] for t in tokens]
        assert padded.shape == (len(set(index)), max(lengths.tolist()), TOKEN_DIM)
        for j, t in zip(index, tokens):
            torch.testing.assert_close(padded[j, : len(t)], t)
            assert torch.all(padded[j, len(t):] == 0)


def test_collate_sequences_pads_to_the_longest() -> None:
    items = [torch.ones(2, TOKEN_DIM), torch.full((5, TOKEN_DIM), 2.0), torch.zeros(1, TOKEN_DIM)]
    padded, lengths = collate_sequences(items)
    assert padded.shape == (3, 5, TOKEN_DIM) and lengths.tolist() == [2, 5, 1]
    assert torch.all(padded[0, :2] == 1) and torch.all(padded[0, 2:] == 0)


# ----------------------------------------------------------------------------- show


def test_show_writes_a_png(linear_root, tmp_path, capsys) -> None:
    root = copy_of(linear_root, tmp_path)
    assert main(["data", "show", f"path={root}", "n=4"]) == 0
    png = root / "show.png"
    assert f"wrote {png}" in capsys.readouterr().out
    data = png.read_bytes()
    assert len(data) > 1000 and data[:8] == b"\x89PNG\r\n\x1a\n"
    out = show(ShowConfig(path=str(root), n=2, split="val", out=str(tmp_path / "val.png")))
    assert out == tmp_path / "val.png" and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="split must be train, val or all"):
        show(ShowConfig(path=str(root), split="test"))


# ----------------------------------------------------------------------------- device


@pytest.mark.skipif(torch.cuda.is_available(), reason="auto is the CPU only where there is no CUDA")
def test_device_cpu_gives_the_bytes_of_the_default_here(linear_root, tmp_path) -> None:
    explicit = run(small(tmp_path / "cpu", device="cpu"), progress=False)
    for x, y in zip(shard_files(linear_root), shard_files(explicit), strict=True):
        assert x.read_bytes() == y.read_bytes(), x.name
    assert (linear_root / CONFIG).read_bytes() == (explicit / CONFIG).read_bytes()
    assert json.loads((explicit / MANIFEST).read_text())["devices"] == {"cpu": 3}
    assert "device" not in read_shard(shard_path(explicit, 0)).attrs  # CPU shards: the attrs they always had


def test_the_device_is_not_a_content_setting(tmp_path) -> None:
    settings = generate.content_settings(small(tmp_path, device="cpu"))
    assert "device" not in settings and settings == generate.content_settings(small(tmp_path))
    assert apply_overrides(DataConfig(), ["device=cpu"]).device == "cpu" and DataConfig().device == "auto"


def test_a_solver_field_added_later_is_recorded_only_away_from_the_old_behaviour(tmp_path) -> None:
    before = {"starts", "inits", "iterations", "lr", "tau", "margin", "control_cost", "init_scale",
              "stop_starts", "stop_rho", "check_every"}  # the solver's settings when init_knots came
    assert set(generate.content_settings(small(tmp_path))["solver"]) == before  # older datasets still match
    knotted = generate.content_settings(apply_overrides(small(tmp_path), ["solver.init_knots=8"]))
    assert knotted["solver"]["init_knots"] == 8
    panda = generate.data_config(["env=panda"])
    assert (panda.solver.init_knots, panda.solver.init_scale) == (8, 1.0)  # envs.panda.solver_defaults


def test_an_unknown_device_is_refused_before_any_work(tmp_path, capsys) -> None:
    assert main(["data", "device=gpu", f"out={tmp_path / 'data'}", "n_specs=2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "ablate data: error: data setting device='gpu': must be one of auto, cpu, cuda"
    assert not (tmp_path / "data").exists()


def test_show_titles_scenes_with_their_formula_and_names_what_it_draws(linear_root, tmp_path) -> None:
    from matplotlib.figure import Figure

    from ablate.data.show import LINES, WRAP, figure, legend_handles, read_scenes, title
    from ablate.stl.polarity import atom_polarity

    root, env, scenes = read_scenes(ShowConfig(path=str(linear_root), n=4))
    assert root == linear_root and len(scenes) == 4
    fig, labels = figure(env, scenes)
    polarity = [v for s in scenes for v in atom_polarity(parse(s.formula)).values()]
    expected = ["start", *(["goals"] if not all(polarity) else []), *(["obstacles"] if any(polarity) else []),
                "demonstrations"]
    assert labels == expected and [t.get_text() for t in fig.legends[0].get_texts()] == expected
    drawn = [ax for ax in fig.axes if ax.axison]
    assert len(drawn) == 4
    for ax, scene in zip(drawn, scenes):
        text = ax.get_title(loc="left")
        head, *lines = text.split("\n")
        demos = f"{len(scene.states)} demo" + ("" if len(scene.states) == 1 else "s")
        assert head == f"#{scene.index} {scene.template}, {demos}"
        assert "".join(lines).replace(" ", "") == scene.formula.replace(" ", "") or len(lines) == LINES
        assert all(len(line) <= WRAP for line in lines) and len(lines) <= LINES
        # the workspace's bounds as the axes' limits and ticks
        lower, upper = env.scene.lower, env.scene.upper
        assert ax.get_xlim() == (lower[0], upper[0]) and list(ax.get_xticks()) == [lower[0], upper[0]]
        assert [t.get_text() for t in ax.get_yticklabels()] == [f"{lower[1]:g}", f"{upper[1]:g}"]
    long = scenes[0].__class__(0, " & ".join(["F[0,10] circle(1.2345, -2.3456, 0.5)"] * 20), "multi", scenes[0].states)
    assert len(title(long).split("\n")) == 1 + LINES and title(long).endswith(" ...")
    out = show(ShowConfig(path=str(linear_root), n=4, out=str(tmp_path / "show.png")))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a maze draws walls, keys and doors: the legend names them
    maze = envs.make("pointmaze")
    formula = parse("!box(-4.5, 3, 1) U[0,100] box(-2.5, 3, 1) & F[0,511] box(-4.5, 3, 1)")
    ax = Figure().subplots()
    maze.draw(ax, formula, torch.zeros(2, 513, 4))
    assert [h.get_label() for h in legend_handles([ax], [formula])] == \
        ["start", "walls", "keys", "doors", "demonstrations"]  # its only goal is a door's key
